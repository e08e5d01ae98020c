"""Per-run credentials and the access-control list generated from an experiment's topology.

The topology maps each actor name to the actors whose areas it may *read* (its neighbours).
An actor may put, declare liveliness tokens and subscribe in its own area
``evo/<run>/<name>/**``; in a neighbour's area it may only subscribe (and receive). The
supervisors (``world``, ``launcher``) may do anything under ``evo/<run>/**``. Everything else
is denied (``default_permission: deny``). The router reads the policy once at start-up, so
slots for actors that may join later must be in the topology from the start.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path

from evomas.bus.keys import Keys, check_actor_name, user_of

SUPERVISORS = ("world", "launcher")
_ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                 "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]
# Reading a neighbour: declaring the subscriber goes in (ingress), its samples go out (egress).
_READ_MESSAGES = ["put", "delete", "declare_subscriber", "declare_liveliness_subscriber",
                  "liveliness_token", "liveliness_query"]

Topology = Mapping[str, Sequence[str]]


def _rule(rule_id: str, key_exprs: list[str], messages: list[str], flows: list[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": flows, "messages": messages,
            "key_exprs": key_exprs}


def _with_kept(keys: Keys, names: Sequence[str]) -> list[str]:
    """The areas of ``names``, and inside them the ``@adv`` keys of zenoh-ext's advanced
    publishers (their kept messages' queryable): wildcards never match a chunk that starts
    with ``@``, so ``area/**`` alone would deny them."""
    return [k for n in names for k in (keys.area(n), f"{keys.area(n)}/@adv/**")]


def _actor_rules(keys: Keys, name: str, neighbours: Sequence[str]) -> list[dict]:
    user = user_of(name)
    if name in SUPERVISORS:
        return [_rule(f"{user}-all", [keys.everything()], _ALL_MESSAGES, ["ingress", "egress"])]
    rules = [_rule(f"{user}-own", _with_kept(keys, [name]), _ALL_MESSAGES, ["ingress", "egress"])]
    if neighbours:
        areas = _with_kept(keys, [check_actor_name(n) for n in neighbours])
        rules.append(_rule(f"{user}-read", areas, [*_READ_MESSAGES, "reply"], ["egress"]))
        rules.append(_rule(f"{user}-sub", areas, ["declare_subscriber", "declare_liveliness_subscriber",
                                                  "query"], ["ingress"]))
    return rules


def access_control(keys: Keys, topology: Topology, mesh: bool = False) -> dict:
    """The ``access_control`` section for the router, default deny, one subject per actor;
    with ``mesh`` the other routers of the run (user ``router``) may do anything in it, since
    each client's traffic is checked at its own router."""
    names = list(dict.fromkeys([*SUPERVISORS, *topology]))
    rules, subjects, policies = [], [], []
    if mesh:
        rules.append(_rule("router-all", [keys.everything()], _ALL_MESSAGES, ["ingress", "egress"]))
        subjects.append({"id": "router", "usernames": ["router"]})
        policies.append({"id": "router", "rules": ["router-all"], "subjects": ["router"]})
    for name in names:
        user = user_of(name)
        own = _actor_rules(keys, name, topology.get(name, ()))
        rules.extend(own)
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": [r["id"] for r in own], "subjects": [user]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def generate_passwords(names: Sequence[str]) -> dict[str, str]:
    """A fresh random password per actor user (and one for the router itself)."""
    users = [user_of(n) for n in dict.fromkeys([*SUPERVISORS, *names])] + ["router"]
    return {u: secrets.token_urlsafe(18) for u in users}


def write_private(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` with file mode 0600 from the first byte."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    return path


def write_credentials(path: Path, passwords: Mapping[str, str], mesh: bool = False) -> Path:
    """The router's dictionary file: one ``user:password`` line per user, mode 0600 (the
    routers' own only for a mesh, where one router logs in to another)."""
    lines = [f"{u}:{p}" for u, p in passwords.items() if mesh or u != "router"]
    return write_private(path, "\n".join(lines) + "\n")


def read_password(path: Path, user: str) -> str:
    """The password of ``user`` from a dictionary file (for actors started by hand)."""
    for line in Path(path).read_text().splitlines():
        name, _, password = line.partition(":")
        if name == user:
            return password
    raise KeyError(f"no credentials for user {user!r} in {path}")
