"""The output-folder check every command uses (sumo_bridge.package_data.check_out_dir)."""

from __future__ import annotations

import threading

from sumo_bridge.package_data import check_out_dir


def test_concurrent_checks_of_one_folder_do_not_fail(tmp_path):
    """Two commands writing into one folder may check it at the same moment; each uses a probe file of
    its own (a shared probe name made one of them fail with 'not writable: No such file or directory')."""
    errors = []

    def work():
        for _ in range(300):
            try:
                check_out_dir(tmp_path)
            except Exception as exc:  # noqa: BLE001 - the test collects whatever is raised
                errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert list(tmp_path.iterdir()) == []  # no probe left behind
