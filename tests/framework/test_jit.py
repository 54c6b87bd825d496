"""The project's one Numba decorator: cached where a cache folder is writable."""

import pytest

from daimyo_mdao import jit


def test_loops_compile_where_no_cache_folder_is_writable(monkeypatch):
    # numba refuses cache=True at import where neither the source folder nor a user cache
    # folder can be written (measured: RuntimeError "no locator available"); the loop
    # then compiles per process instead of failing the import
    calls = []

    def fake_njit(cache, **options):
        calls.append((cache, options))
        if cache:
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return lambda func: func

    monkeypatch.setattr(jit, "njit", fake_njit)
    f = jit.cached_njit(fastmath={"contract"})(lambda x: x + 1)
    assert f(1) == 2
    assert calls == [(True, {"fastmath": {"contract"}}), (False, {"fastmath": {"contract"}})]


def test_other_compile_errors_are_not_swallowed(monkeypatch):
    def broken_njit(cache, **options):
        raise TypeError("bad option")

    monkeypatch.setattr(jit, "njit", broken_njit)
    with pytest.raises(TypeError, match="bad option"):
        jit.cached_njit(bogus=True)(lambda x: x)


def test_without_numba_the_function_stays_python(monkeypatch):
    monkeypatch.setattr(jit, "njit", None)

    def f(x):
        return 2 * x

    assert jit.cached_njit()(f) is f
