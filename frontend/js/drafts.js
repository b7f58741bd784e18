// Drafts of unsaved edits in local storage: one per calibration, so that a reload, a crash or a closed tab
// loses nothing. The editor writes it while editing and offers it back when the calibration is opened.

const PREFIX = 'shiftcal.draft.';

/** The draft of calibration `name`, or null. {name, base_version, saved_at, current, changes: {param: {x?, y?, values?}}}. */
export function loadDraft(name, kind = 'params') {
  try {
    const raw = localStorage.getItem(`${PREFIX}${kind}.${name}`);
    if (!raw) return null;
    const d = JSON.parse(raw);
    return d && typeof d === 'object' && d.changes ? d : null;
  } catch { return null; }
}

/** Stores a draft; returns false (and leaves the old one) when local storage is full or unavailable. */
export function saveDraft(name, draft, kind = 'params') {
  try {
    localStorage.setItem(`${PREFIX}${kind}.${name}`, JSON.stringify({ ...draft, name, saved_at: new Date().toISOString() }));
    return true;
  } catch { return false; }
}

export function dropDraft(name, kind = 'params') {
  try { localStorage.removeItem(`${PREFIX}${kind}.${name}`); } catch { /* unavailable */ }
}
