"""The OpenMP wait defaults are set only where the user set neither variable."""

from __future__ import annotations

from follow.app.openmp_env import OPENMP_DEFAULTS, apply_openmp_defaults


def test_defaults_fill_an_empty_environment() -> None:
    env: dict[str, str] = {}
    apply_openmp_defaults(env)
    assert env == {"OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "10000"}
    assert env == OPENMP_DEFAULTS


def test_a_users_wait_policy_is_left_alone() -> None:
    env = {"OMP_WAIT_POLICY": "ACTIVE"}
    apply_openmp_defaults(env)
    assert env == {"OMP_WAIT_POLICY": "ACTIVE"}  # no spin count capping an active policy


def test_a_users_spin_count_is_left_alone() -> None:
    env = {"GOMP_SPINCOUNT": "0", "PATH": "/bin"}
    apply_openmp_defaults(env)
    assert env == {"GOMP_SPINCOUNT": "0", "PATH": "/bin"}
