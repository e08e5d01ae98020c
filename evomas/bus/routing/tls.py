"""TLS for runs that leave the machine: a certificate authority of the run's own.

A run started with ``--listen tls/HOST:PORT`` makes, in ``recordings/<run>/tls/``, a fresh CA
and a router certificate it signs (ECDSA P-256, valid for ``DAYS`` days) for the names a
client may dial: HOST itself, or every address of this machine when HOST is a wildcard, plus
127.0.0.1, localhost and the host name. The CA's private key is deleted as soon as the router
certificate is signed, so nobody, not even the run, can mint another certificate under it.
Clients verify the router against ``ca.pem`` (zenoh's ``root_ca_certificate``), the one file
besides its own credentials that an actor on another host needs; the user/password check and
the access-control list work over TLS as over TCP. The certificates are made with the
``openssl`` command (present on every Linux), not with a Python dependency.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

DAYS = 30
WILDCARDS = ("0.0.0.0", "::", "[::]")


@dataclass(frozen=True)
class RouterCertificate:
    """The files of a run's TLS: the CA certificate (public), the router's key (0600) and certificate."""

    ca: Path
    key: Path
    certificate: Path


def _openssl(*args: str) -> None:
    done = subprocess.run(["openssl", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"openssl {args[0]} failed: {done.stderr.strip().splitlines()[-1:]}")


def _names(host: str) -> list[str]:
    """The subjectAltName entries of the router certificate for a router listening on ``host``."""
    names = {"127.0.0.1", "localhost", socket.gethostname()}
    if host in WILDCARDS:
        names |= {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
    else:
        names.add(host.strip("[]"))
    entries = []
    for name in sorted(names):
        try:
            entries.append(f"IP:{ipaddress.ip_address(name)}")
        except ValueError:
            entries.append(f"DNS:{name}")
    return entries


def _key(path: Path) -> None:
    _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", str(path))
    os.chmod(path, 0o600)


def run_certificates(folder: Path, host: str) -> RouterCertificate:
    """A new CA and the router certificate it signs for ``host``, in ``folder`` (created)."""
    folder.mkdir(mode=0o700)
    out = RouterCertificate(folder / "ca.pem", folder / "router.key", folder / "router.pem")
    with tempfile.TemporaryDirectory() as scratch:
        ca_key, request, extensions = Path(scratch) / "ca.key", Path(scratch) / "router.csr", Path(scratch) / "ext"
        _key(ca_key)
        _openssl("req", "-x509", "-new", "-key", str(ca_key), "-out", str(out.ca), "-days", str(DAYS),
                 "-subj", "/CN=evomas run CA")
        _key(out.key)
        _openssl("req", "-new", "-key", str(out.key), "-out", str(request), "-subj", "/CN=evomas router")
        extensions.write_text(f"subjectAltName={','.join(_names(host))}\nbasicConstraints=CA:FALSE\n"
                              "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth\n")
        _openssl("x509", "-req", "-in", str(request), "-CA", str(out.ca), "-CAkey", str(ca_key),
                 "-CAcreateserial", "-CAserial", str(Path(scratch) / "ca.srl"), "-out", str(out.certificate),
                 "-days", str(DAYS), "-extfile", str(extensions))
    return out  # the CA key went with the scratch folder
