"""The identity provider's key set as the OpenID client reads it over HTTP: a document that is not a JSON
object, or holds no ``keys`` list, is the provider's failure (``UpstreamFailed``, 502) naming the URL, never a
crash inside the JOSE library; a proper key set is read."""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from joserfc.jwk import KeySet, RSAKey

from backend.services import oidc
from backend.services.errors import UpstreamFailed

KEY = RSAKey.generate_key(2048, parameters={"kid": "k1", "use": "sig", "alg": "RS256"})
DOCUMENTS = {
    "/good": KeySet([KEY]).as_dict(private=False),
    "/list": [KeySet([KEY]).as_dict(private=False)],
    "/no-keys": {"issuer": "x"},
    "/keys-not-a-list": {"keys": {"kid": "k1"}},
}


@pytest.fixture(scope="module")
def provider():
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def do_GET(self):
            data = json.dumps(DOCUMENTS[self.path]).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_a_key_set_is_read(provider):
    keys = oidc._keys(provider + "/good", refresh=True)
    assert keys.get_by_kid("k1").as_dict(private=False)["n"] == KEY.as_dict(private=False)["n"]


@pytest.mark.parametrize(
    ("path", "says"),
    [
        ("/list", "not an object"),
        ("/no-keys", "no 'keys' list"),
        ("/keys-not-a-list", "no 'keys' list"),
    ],
)
def test_a_malformed_key_set_is_the_providers_failure(provider, path, says):
    with pytest.raises(UpstreamFailed) as exc:
        oidc._keys(provider + path, refresh=True)
    assert says in str(exc.value) and provider + path in str(exc.value)
