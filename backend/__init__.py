"""ShiftCal backend: the numeric core (``backend.sim``, ``backend.tcu``) and the web server (``backend.api``)."""
