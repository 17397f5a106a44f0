"""`gcs keygen PATH --passphrase`: a key file MAVProxy can pair with (docs/security.md, "MAVProxy").

The passphrase is read from standard input (a prompt, twice, on a terminal), never from the command
line, where `ps` shows it. The key written is MAVProxy's for that passphrase
(``protocols.signing.passphrase_key``: SHA-256 of its ASCII bytes), so `gcs fly --key PATH`,
`firmware-sim --key-file PATH` and MAVProxy's `signing key PASSPHRASE` (or a line
`HOST:PORT PASSPHRASE` in ~/.mavproxy/signing.keys) all sign with the same 32 bytes.
"""

from __future__ import annotations

import getpass
import sys
from typing import TextIO

from gcs.errors import LinkError
from protocols.signing import passphrase_key


def read_passphrase(stream: TextIO | None = None) -> str:
    """One passphrase: from a terminal (asked twice, not echoed) or the first line of a pipe."""
    stream = sys.stdin if stream is None else stream
    if stream.isatty():
        first = getpass.getpass("passphrase: ")
        if getpass.getpass("again: ") != first:
            raise LinkError("gcs keygen --passphrase: the two passphrases differ; run it again")
        return first
    return stream.readline().rstrip("\r\n")


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key (MAVProxy's rule); LinkError naming the fix for a passphrase it cannot use."""
    if not passphrase:
        raise LinkError("gcs keygen --passphrase: no passphrase on standard input; pipe one in (e.g. from a "
                        "password manager) or run it in a terminal")
    try:
        return passphrase_key(passphrase)
    except ValueError as exc:
        raise LinkError(f"gcs keygen --passphrase: {exc}") from None
