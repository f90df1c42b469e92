"""The shared-memory ports that would hang a node's start: found and removed, and nothing
else (a live or initialised port, a young one, one held open)."""

from __future__ import annotations

import os
import time

from tstbi_ros.ros.shm import remove_half_created_ports


def _age(path, seconds):
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_only_old_empty_unheld_ports_are_removed(tmp_path):
    broken = tmp_path / "fastrtps_port22663"
    broken.touch()
    _age(broken, 60)
    (tmp_path / "sem.fastrtps_port22663_mutex").write_bytes(b"\0" * 32)
    young = tmp_path / "fastrtps_port22665"
    young.touch()
    sized = tmp_path / "fastrtps_port22667"
    sized.write_bytes(b"\0" * 52400)
    _age(sized, 60)
    held = tmp_path / "fastrtps_port22669"
    held.touch()
    _age(held, 60)
    lock = tmp_path / "fastrtps_port22671_el"
    lock.touch()
    _age(lock, 60)
    with held.open("rb"):
        removed = remove_half_created_ports(10.0, shm=tmp_path)
    assert removed == ["fastrtps_port22663"]
    assert not broken.exists() and not (tmp_path / "sem.fastrtps_port22663_mutex").exists()
    assert young.exists() and sized.exists() and held.exists() and lock.exists()


def test_no_shared_memory_folder_is_nothing_to_do(tmp_path):
    assert remove_half_created_ports(shm=tmp_path / "absent") == []
