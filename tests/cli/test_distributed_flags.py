"""Mistakes in the multi-process flags of `train` and `eval`: one line, exit 2, before any process is started."""

from __future__ import annotations

import pytest

from tests.conftest import assert_user_error, run_cli


@pytest.mark.fast
@pytest.mark.parametrize(
    "args, words",
    [
        (["train", "--num-processes", "2", "--process-id", "1"], ["need --coordinator"]),
        (["train", "--coordinator", "127.0.0.1:9", "--num-processes", "2"], ["needs --num-processes P and --process-id I"]),
        (["train", "--coordinator", "localhost"], ["--coordinator", "HOST:PORT"]),
        (["eval", "--coordinator", "127.0.0.1:70000"], ["--coordinator", "a port from 1 to 65535"]),
        (["eval", "--coordinator", "auto"], ["found no cluster launcher"]),
    ],
)
def test_bad_distributed_flags(tmp_path, args, words):
    assert_user_error(run_cli(*args, "--out", str(tmp_path / "out"), timeout=120), *words)
    assert not (tmp_path / "out").exists()
