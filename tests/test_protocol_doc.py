"""docs/protocol.md stays in step with server/protocol.py (and the codes the server refuses with)."""

from __future__ import annotations

import json
import re
import typing
from pathlib import Path

import pytest

from touchteleop import protocol

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "protocol.md").read_text()
SERVER = ROOT / "server"


def client_models() -> list[type]:
    return list(typing.get_args(protocol.ClientMessage))


def client_types() -> set[str]:
    types = {m.model_fields["type"].annotation.__args__[0] for m in client_models()}
    assert types == set(protocol.CLIENT_TYPES), "CLIENT_TYPES and the message union disagree"
    return types


def server_types() -> set[str]:
    """Every ``"type": "..."`` the protocol module builds, plus the binary frame."""
    found = set(re.findall(r'"type":\s*"(\w+)"', (SERVER / "protocol.py").read_text()))
    return found | {"frame"}


def error_codes() -> set[str]:
    """Codes raised in protocol.py and refused with anywhere in the server."""
    pattern = re.compile(r'(?:ProtocolError\(|SessionError\(|refuse\(\w+,|\berror\()\s*"(\w+)"')
    codes: set[str] = set()
    for path in SERVER.rglob("*.py"):
        codes |= set(pattern.findall(path.read_text()))
    return codes


def mentioned(word: str) -> bool:
    return f"`{word}`" in DOC


def test_the_scan_finds_what_it_should():
    assert {"pointer", "ping"} <= client_types()
    assert {"hello", "error", "pong", "input", "frame"} <= server_types()
    assert {"binary_not_accepted", "too_large", "invalid_json", "invalid_message", "unknown_type",
            "invalid_field"} <= error_codes()


def test_the_doc_names_the_protocol_version():
    assert f"Version **{protocol.PROTOCOL_VERSION}**" in DOC
    assert '"version": 1' in DOC and protocol.PROTOCOL_VERSION == 1


@pytest.mark.parametrize("kind", sorted(client_types()))
def test_every_client_message_type_and_field_is_documented(kind):
    assert re.search(rf"^### .*`{kind}`", DOC, re.M) or re.search(rf"^\| `{kind}` \|", DOC, re.M), kind
    model = next(m for m in client_models() if m.model_fields["type"].annotation.__args__[0] == kind)
    for field in model.model_fields:
        assert mentioned(field), f"{kind}.{field} is not in docs/protocol.md"


@pytest.mark.parametrize("kind", sorted(server_types()))
def test_every_server_message_type_is_documented(kind):
    assert re.search(rf"^##+ .*`{kind}`", DOC, re.M), f"no section for server message {kind!r}"


def test_every_server_message_field_is_documented():
    samples = [
        protocol.hello("id", {}), protocol.error("too_large", "x"), protocol.pong(1.0, 2.0),
        protocol.input_result(1, False, "far"),
    ]
    if hasattr(protocol, "session"):
        samples.append(protocol.session({"operator": None, "clients": [], "estop": False}, "id", "operator"))
    for text in samples:
        for field in json.loads(text):
            assert mentioned(field), f"{field} of {json.loads(text)['type']} is not in docs/protocol.md"
    header, _ = protocol.split_frame(protocol.frame_message(
        {"type": "frame", "version": 1, "id": 1, "t": 0.0, "seq": 0, "state": {}}, b""))
    for field in header:
        assert mentioned(field)


@pytest.mark.parametrize("code", sorted(error_codes()))
def test_every_error_code_is_documented(code):
    assert re.search(rf"^\| `{code}` \|", DOC, re.M), f"error code {code!r} missing from the errors table"


def test_the_doc_describes_the_frame_layout_and_the_size_limit():
    assert "big-endian" in DOC and "JPEG" in DOC
    assert "server.max_message_bytes" in DOC and "1024" in DOC
    assert "1009" in DOC
