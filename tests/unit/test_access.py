"""The router's access-control policy, read back as the rules a reviewer would check."""

from __future__ import annotations

import pytest

from rigkit.router.access import AccessSettings, access_control
from rigkit.settings import SettingsError


def _grants(policy):
    """(common name, message, flow, key) for every combination the policy allows."""
    rules = {r["id"]: r for r in policy["rules"]}
    names = {s["id"]: s["cert_common_names"] for s in policy["subjects"]}
    out = set()
    for p in policy["policies"]:
        for rule in (rules[r] for r in p["rules"]):
            for subject in p["subjects"]:
                for name in names[subject]:
                    for m in rule["messages"]:
                        for f in rule["flows"]:
                            out |= {(name, m, f, k) for k in rule["key_exprs"]}
    return out


def test_only_the_controller_may_put_the_command_the_plant_the_measurements_the_hmi_actions():
    policy = access_control(AccessSettings())
    assert policy["default_permission"] == "deny" and policy["enabled"] is True
    puts = {(n, k) for n, m, f, k in _grants(policy) if m == "put" and f == "ingress"}
    assert puts == {
        ("controller", "stickslip/rig/top_drive/command"),
        ("controller", "stickslip/rig/drawworks/command"),
        ("controller", "stickslip/mwd/probe"),
        ("controller", "stickslip/operator/status"),
        ("hmi", "stickslip/operator/action"),
        ("plant", "stickslip/mwd/bit"),
        ("plant", "stickslip/rig/surface"),
        ("plant", "stickslip/rig/top_drive/lease"),
        ("plant", "stickslip/rig/drawworks/status"),
        ("plant", "stickslip/sim/clock"),
    }
    readers = {(n, m, f) for n, m, f, k in _grants(policy) if n == "review"}
    assert readers == {
        ("review", "declare_subscriber", "ingress"),
        ("review", "declare_subscriber", "egress"),
        ("review", "put", "egress"),  # what the router delivers to it
    }


def test_an_empty_role_is_left_out_not_a_wildcard():
    policy = access_control(AccessSettings(readers=[]))
    assert all(s["cert_common_names"] for s in policy["subjects"])
    assert "readers" not in {s["id"] for s in policy["subjects"]}


def test_a_name_in_two_roles_is_refused():
    with pytest.raises(SettingsError, match=r"access\.readers: 'controller' is already"):
        AccessSettings(readers=["controller"])
