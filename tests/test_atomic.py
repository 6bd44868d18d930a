"""dessin.atomic: the new file is fsynced, renamed into place, and then its folder fsynced."""

import os
import stat

from dessin import atomic


def test_the_folder_is_fsynced_after_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        st = os.fstat(fd)
        events.append(("fsync folder" if stat.S_ISDIR(st.st_mode) else "fsync file", st.st_ino))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", None))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    atomic.write_json(tmp_path / "pose.json", {"a": 1})
    assert [e[0] for e in events] == ["fsync file", "replace", "fsync folder"]
    assert events[2][1] == tmp_path.stat().st_ino
    assert (tmp_path / "pose.json").read_text() == '{\n  "a": 1\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["pose.json"]  # no temporary file left
