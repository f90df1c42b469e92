"""Key folders and tags (ROS-free): who may read a key, what verifies, what is refused."""

from __future__ import annotations

import os
import stat

import pytest

from tstbi_ros.security.errors import KeyFileError
from tstbi_ros.security.keys import create_keys, load_keys
from tstbi_ros.security.tags import Signer, Verifier


def _ring(tmp_path):
    create_keys(tmp_path / "k", stations=["GM00", "GM08"], trains=["T1"], operators=["disp-1"])
    return load_keys(tmp_path / "k")


def test_keys_are_owner_only_and_never_overwritten(tmp_path):
    files = create_keys(tmp_path / "k", stations=["GM00"], trains=["T1"], operators=["d"])
    assert sorted(f.name for f in files) == ["operator-d.key", "safety-T1.key", "station-GM00.key"]
    for f in files:
        assert stat.S_IMODE(f.stat().st_mode) == 0o600
    assert stat.S_IMODE((tmp_path / "k").stat().st_mode) == 0o700
    ring = load_keys(tmp_path / "k")
    assert ring.ids("station") == ["station:GM00"] and len(ring.get("safety:T1")) == 32
    with pytest.raises(KeyFileError, match="exists; refusing to overwrite"):
        create_keys(tmp_path / "k", stations=["GM00"], trains=[], operators=[])
    os.chmod(files[0], 0o644)
    with pytest.raises(KeyFileError, match=r"let others read it; chmod 600"):
        load_keys(tmp_path / "k")


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("station-GM00.key", "zz", "64 hex digits"),
        ("robot-R2.key", "00" * 32, "not a key file name"),
    ],
)
def test_a_bad_key_file_is_named(tmp_path, name, text, message):
    folder = tmp_path / "k"
    folder.mkdir()
    path = folder / name
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(KeyFileError, match=message) as err:
        load_keys(folder)
    assert str(path) in str(err.value)
    with pytest.raises(KeyFileError, match="no such key folder"):
        load_keys(tmp_path / "none")


def test_a_tag_verifies_once_and_only_with_its_key(tmp_path):
    ring = _ring(tmp_path)
    signer = Signer("station:GM00", ring.get("station:GM00"))
    verifier = Verifier(ring)
    c = signer.next_counter()
    body = b"block 0" + c.to_bytes(8, "little")
    t = signer.tag(body)

    def check(key_id="station:GM00", counter=c, payload=body, tag_bytes=t, expected=None):
        return verifier.problem(
            key_id, counter, payload, tag_bytes, expected=expected or key_id, channel="/gm"
        )

    assert (
        check(payload=body + b"x") == "tag does not verify with 'station:GM00' (forged or altered)"
    )
    assert check(tag_bytes=b"") == "not signed"
    assert "not 'station:GM08'" in check(expected="station:GM08")  # another station's key
    assert check() == ""
    assert check() == f"counter {c} not above {c} (a replayed message)"
    # a forger without the key: any key id it names, its tag does not verify
    forged = Signer("station:GM00", b"\0" * 32)
    assert "does not verify" in check(counter=c + 5, tag_bytes=forged.tag(body))
    # a counter keeps growing across a restart of the signer
    assert Signer("station:GM00", ring.get("station:GM00")).next_counter() > c
