"""Who may use a sweep's cluster (docs/security.md, docs/sweeps.md).

A Dask scheduler runs what any client submits, on its workers, as their user.
``cluster_security`` gives the ``distributed.security.Security`` for a ``tls://``
scheduler: the certificate options (CA, this client's certificate and key), else Dask's
own configuration (``distributed.comm.tls.*``); every mistake is one line before any
connection. ``open_network_warning`` is the one-line warning for a plain ``tcp://`` or
``ws://`` scheduler on a host other than this one (and for ``wss://``, whose client
certificates these options do not give).
"""

from __future__ import annotations

import ipaddress
import ssl
from pathlib import Path
from urllib.parse import urlsplit

from ...errors import UserError

OPTIONS = ("--tls-ca-file", "--tls-cert", "--tls-key")


def _protocol_and_host(scheduler: str) -> tuple[str, str]:
    """("tcp", "10.0.0.5") for tcp://10.0.0.5:8786; Dask's default protocol is tcp."""
    address = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    parts = urlsplit(address)
    return parts.scheme, parts.hostname or ""


def _is_local(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


PLAIN = {"tcp": "plain TCP", "ws": "a plain WebSocket"}  # no encryption, no client check


def open_network_warning(scheduler: str | None) -> str | None:
    """The warning for a plain tcp:// or ws:// scheduler (or a wss:// one) on another host,
    or None."""
    if not scheduler:
        return None
    protocol, host = _protocol_and_host(scheduler)
    if _is_local(host) or protocol not in (*PLAIN, "wss"):
        return None
    advice = "use tls:// with --tls-ca-file, --tls-cert and --tls-key (docs/security.md)"
    if protocol == "wss":
        return (
            f"warning: --scheduler {scheduler} is WebSocket over TLS without this client's "
            "certificate (the certificate options are for tls://): unless the cluster "
            "requires certificates of its own configuration, anyone who reaches it can run "
            f"code on its workers; {advice}"
        )
    return (
        f"warning: --scheduler {scheduler} is {PLAIN[protocol]}: the cluster is open to its "
        f"network (anyone who reaches it can run code on its workers); {advice}"
    )


def cluster_security(scheduler: str | None, ca_file=None, cert=None, key=None):
    """The Security for ``scheduler`` (None: Dask's default), or a one-line UserError:
    certificate options without a tls:// scheduler, a file that is not there, a tls://
    scheduler without this client's certificate, a certificate or key that does not load."""
    given = {o: v for o, v in zip(OPTIONS, (ca_file, cert, key), strict=True) if v}
    protocol = _protocol_and_host(scheduler)[0] if scheduler else None
    if given and protocol != "tls":
        option = next(iter(given))
        got = f" (got {scheduler})" if scheduler else " (without --scheduler the cluster is local)"
        raise UserError(f"{option}: only with --scheduler tls://HOST:PORT{got}")
    for option, path in given.items():
        if not Path(path).is_file():
            raise UserError(f"{option} {path}: no such file")
    if protocol != "tls":
        return None
    from distributed.security import Security

    # an option not given is Dask's configuration (distributed.comm.tls.*), as Security reads it
    fields = dict(zip(OPTIONS, ("tls_ca_file", "tls_client_cert", "tls_client_key"), strict=True))
    security = Security(require_encryption=True, **{fields[o]: str(v) for o, v in given.items()})
    if not security.tls_client_cert:  # type: ignore[attr-defined]  # a __slots__ field
        raise UserError(
            f"--scheduler {scheduler}: a TLS cluster needs this client's certificate: "
            "--tls-cert and --tls-key (with --tls-ca-file, the CA that signed the "
            "cluster's), or Dask's distributed.comm.tls.client configuration "
            "(docs/sweeps.md)"
        )
    try:
        security.get_connection_args("client")  # loads the CA, certificate and key now
    except (ssl.SSLError, OSError, ValueError) as exc:
        raise UserError(
            f"--scheduler {scheduler}: the TLS certificate options do not load "
            f"({' '.join(str(exc).split())})"
        ) from None
    return security
