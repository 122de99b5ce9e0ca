"""The command line asks for one BLAS thread per process, and keeps the user's choice."""
from castor_tsypkin.cli import BLAS_THREAD_VARIABLES, single_threaded_blas


def test_single_threaded_blas_sets_only_what_the_user_left_open():
    env = {"OMP_NUM_THREADS": "4", "PATH": "/bin"}
    set_now = single_threaded_blas(env)
    assert set_now == [v for v in BLAS_THREAD_VARIABLES if v != "OMP_NUM_THREADS"]
    assert env["OMP_NUM_THREADS"] == "4" and env["PATH"] == "/bin"
    assert all(env[v] == "1" for v in set_now)
    # a second call changes nothing
    assert single_threaded_blas(env) == []
