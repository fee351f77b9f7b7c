"""The package as installed: registration and the demo (the import rules are in test_import_rules.py)."""

from __future__ import annotations


def test_registration_is_idempotent():
    import gymnasium
    import pettingzoo

    from soc_envs.registration import register_all

    before = (len(gymnasium.registry), len(pettingzoo.parallel_registry), len(pettingzoo.aec_registry))
    register_all()
    after = (len(gymnasium.registry), len(pettingzoo.parallel_registry), len(pettingzoo.aec_registry))
    assert before == after
    assert "soc/catch-v0" in pettingzoo.parallel_registry and "soc/pac-boy-v0" in pettingzoo.aec_registry


def test_demo_prints_every_env(capsys):
    from soc_envs import demo

    demo.main(["--episodes", "2", "--seed", "3"])
    out = capsys.readouterr().out
    for name in ("catch_v0 size=24", "catch_v0 size=48", "catch_v0 size=84", "pac_boy_v0"):
        assert name in out
    assert "upper bound" in out
