"""The environment card, docs/environment.md, assembled from the docstrings of
:class:`abs_env.env.ABSEnv` (``abs_env/ABS-v0``) and :class:`abs_env.env.ABSEnvV1`
(``abs_env/ABS-v1``), as Gymnasium generates its environment pages from its env docstrings.

    python -m abs_env.card > docs/environment.md

Each docstring is a summary line and ``## Section`` blocks of Markdown. The prose comes from
the docstrings; the tables are computed from the code and joined to the docstrings' own:

- the header table: the action and observation spaces of the env objects;
- Observation Space: index and scale from :mod:`abs_env.observation`, joined to the docstring's
  table of sources per ``obs_mode`` (every observation field must have a row);
- Rewards: the default weights of the reward dataclasses;
- Starting State: :func:`abs_env.scenarios.describe` with each scenario's longest episode;
- Arguments: type and default from the signature of :class:`abs_env.core.ABSCore` (and the env's
  ``render_mode``), joined to the docstring's range and meaning (every keyword must have a row,
  and every choice the code accepts must be named in its range), then the fields of
  ``sensor_faults`` and ``vehicle_params``.

A missing row raises ``ValueError``, so the card cannot fall behind the code; tests/test_docs.py
checks that docs/environment.md is what this module prints now.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys

from abs_env import env as E
from abs_env import interface as I
from abs_env import observation as O
from abs_env import scenarios as S
from abs_env.core import ABSCore, ACTION_MODES, OBS_MODES, V1_ACTION_MODES, RewardWeights
from abs_env.estimation import ESTIMATORS
from abs_env.sensors import CHANNELS, SensorFaults
from abs_env.tires import TIRE_MODELS
from abs_env.vehicle import VehicleParams

SECTIONS = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State", "Episode End",
            "Arguments", "Vector Environment", "Rendering", "Version History")
"""The sections of the card, in Gymnasium's order; each docstring has some of them."""
ENVS = (("abs_env/ABS-v1", E.ABSEnvV1), ("abs_env/ABS-v0", E.ABSEnv))
CORE_ONLY = ("self", "num_envs", "interface")  # ABSCore parameters that are not env keywords
CHOICES = {
    "scenario": tuple(S.REGISTRY),
    "tire": TIRE_MODELS,
    "obs_mode": OBS_MODES,
    "estimator": tuple(ESTIMATORS),
    "render_mode": E.RENDER_MODES,
}
V0_CHOICES = {**CHOICES, "action_mode": ACTION_MODES}
V1_CHOICES = {**CHOICES, "action_mode": V1_ACTION_MODES, "action_scale": I.ACTION_SCALES}


def sections(cls: type) -> tuple[str, dict[str, str]]:
    """(summary line, {section title: Markdown body}) of an env class's docstring."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    head, *blocks = re.split(r"^## ", doc, flags=re.M)
    out = {}
    for block in blocks:
        title, _, body = block.partition("\n")
        if title.strip() not in SECTIONS:
            raise ValueError(f"{cls.__name__}: unknown docstring section {title.strip()!r}; valid: {', '.join(SECTIONS)}")
        out[title.strip()] = body.strip()
    return _markdown(head.strip()), out


def _markdown(text: str) -> str:
    """Sphinx roles (:class:`x`) and reST literals (``x``) of the docstrings as Markdown code."""
    text = re.sub(r":(?:class|func|mod|meth|data):`([^`]+)`", r"`\1`", text)
    return re.sub(r"(?<!`)``([^`\n]+)``(?!`)", r"`\1`", text)


def _split_table(body: str) -> tuple[str, list[list[str]], str]:
    """(text before, rows of the first Markdown table without its header, text after)."""
    lines = body.split("\n")
    start = next((k for k, line in enumerate(lines) if line.startswith("|")), None)
    if start is None:
        raise ValueError(f"no table in: {body[:60]!r}")
    end = next((k for k in range(start, len(lines)) if not lines[k].startswith("|")), len(lines))
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines[start + 2 : end]]
    return "\n".join(lines[:start]).rstrip(), rows, "\n".join(lines[end:]).strip()


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def _join(*parts: str) -> str:
    return "\n\n".join(p for p in parts if p)


def _num(value: float) -> str:
    return f"{value:g}"


def _indices(sl) -> str:
    if isinstance(sl, int):
        return str(sl)
    return f"{sl.start}–{sl.stop - 1}"


# ---------------------------------------------------------------- computed tables
def observation_table(body: str, fields: tuple[str, ...], who: str) -> str:
    """The docstring's table of sources per obs_mode, with index and scale from abs_env.observation."""
    before, rows, after = _split_table(body)
    by_name = {r[0]: r for r in rows}
    missing = sorted(set(fields) - set(by_name))
    extra = sorted(set(by_name) - set(fields))
    if missing or extra:
        raise ValueError(f"{who} Observation Space table: missing rows {missing}, unknown rows {extra}")
    scales = {**O.SCALES, **{name: 1.0 for name in O.V1_FIELDS}}
    out = []
    for name in fields:
        _, unit, *sources = by_name[name]
        scale = _num(float(f"{scales[name]:.4g}"))
        out.append([_indices(O.SLICES_V1[name]), f"`{name}`", *sources, scale if unit == "-" else f"{scale} {unit}"])
    table = _table(["index", "name", "`estimated` (default)", "`measured`", "`true`", "scale"], out)
    return _join(before, table, after)


def weights_text(cls: type) -> str:
    values = ", ".join(f"`{f.name}` {_num(f.default)}" for f in dataclasses.fields(cls))
    return f"Default weights (`{cls.__module__}.{cls.__name__}`): {values}."


def scenario_table(control_dt: float) -> str:
    rows = []
    for name, description in S.describe():
        longest = S.max_duration(S.get_scenario(name))
        rows.append([f"`{name}`", description, _num(longest), int(round(longest / control_dt))])
    return _table(["scenario", "manoeuvre", "longest episode (s)", "`ABS-v1` max_episode_steps"], rows)


def _default(name: str, value, env) -> str:
    if value is inspect.Parameter.empty:
        return "required"
    if value is None and name in ("action_mode", "action_scale"):
        actual = getattr(env.unwrapped.core, name)
        return "None" if actual is None else f"`{actual!r}`"
    return f"`{value!r}`"


def arguments_table(body: str, env, choices: dict, who: str, complete: bool) -> str:
    """The docstring's argument table with type and default from the signature, checked against the code."""
    before, rows, after = _split_table(body)
    params = {n: p for n, p in inspect.signature(ABSCore.__init__).parameters.items() if n not in CORE_ONLY}
    params["render_mode"] = inspect.signature(E.ABSEnv.__init__).parameters["render_mode"]
    names = [r[0] for r in rows]
    if complete and set(names) != set(params):
        raise ValueError(f"{who} Arguments table: missing {sorted(set(params) - set(names))}, "
                         f"unknown {sorted(set(names) - set(params))}")
    if not set(names) <= set(params):
        raise ValueError(f"{who} Arguments table: unknown {sorted(set(names) - set(params))}")
    out = []
    for name, valid, meaning in rows:
        for choice in choices.get(name, ()):
            if f"`{choice}`" not in valid:
                raise ValueError(f"{who} Arguments: the range of {name} does not name the valid value {choice!r}")
        p = params[name]
        annotation = str(p.annotation).replace("|", "or")
        out.append([f"`{name}`", f"`{annotation}`", _default(name, p.default, env), valid, meaning])
    return _join(before, _table(["argument", "type", "default", "valid range", "meaning"], out), after)


def sensor_faults_table() -> str:
    rows = [[f"`{f.name}`", f"`{f.default!r}`"] for f in dataclasses.fields(SensorFaults)]
    return _join("`sensor_faults` fields (`abs_env.sensors.SensorFaults`; channels: "
                 + ", ".join(f"`{c}`" for c in CHANNELS) + "):",
                 _table(["field", "default"], rows))


def vehicle_params_table() -> str:
    rows = []
    for f in dataclasses.fields(VehicleParams):
        lo, hi = f.metadata["range"]
        rows.append([f"`{f.name}`", _num(f.default), f"{_num(lo)}–{_num(hi)}", f.metadata["unit"], f.metadata["doc"]])
    return _join("`vehicle_params` fields (`abs_env.vehicle.VehicleParams`; the default is "
                 "`VehicleParams.paper_sedan()`; change some with `.replace(**fields)`):",
                 _table(["field", "default", "range", "unit", "meaning"], rows))


# ---------------------------------------------------------------- the page
def _section(title: str, body: str, version: str, env) -> str:
    """One version's body of a section, with its computed tables."""
    v1 = version.endswith("v1")
    who = f"{type(env.unwrapped).__name__} docstring:"
    if title == "Observation Space":
        fields = O.V1_FIELDS if v1 else (*O.WHEEL_FIELDS, *O.GLOBAL_FIELDS)
        return observation_table(body, fields, who)
    if title == "Rewards":
        return _join(body, weights_text(I.RewardWeightsV1 if v1 else RewardWeights))
    if title == "Starting State" and not v1:
        return _join(body, scenario_table(env.unwrapped.core.control_dt))
    if title == "Arguments":
        table = arguments_table(body, env, V1_CHOICES if v1 else V0_CHOICES, who, complete=not v1)
        return table if v1 else _join(table, sensor_faults_table(), vehicle_params_table())
    return body


def header(envs: list) -> str:
    rows = [
        ["Action Space", *(f"`{env.action_space}`" for _, env in envs)],
        ["Action Space (`action_mode=\"valve\"`)", *(f"`{E.action_space('valve')}`" for _ in envs)],
        ["Observation Space", *(f"`{env.observation_space}`" for _, env in envs)],
        ["import", *(f"`gymnasium.make(\"{env_id}\")` after `import abs_env`" for env_id, _ in envs)],
        ["class", *(f"`abs_env.env.{type(env.unwrapped).__name__}`" for _, env in envs)],
        ["vector env", *(f"`gymnasium.make_vec(\"{env_id}\", num_envs=N)`" for env_id, _ in envs)],
    ]
    return _table([" ", *(f"`{env_id}`" for env_id, _ in envs)], rows)


def page() -> str:
    """docs/environment.md as Markdown."""
    envs = [(env_id, E.make_v1() if cls is E.ABSEnvV1 else cls()) for env_id, cls in ENVS]
    docs = {env_id: sections(cls) for env_id, cls in ENVS}
    parts = [
        "<!-- Generated by `python -m abs_env.card > docs/environment.md` from the docstrings of "
        "abs_env.env.ABSEnv and ABSEnvV1 and the code (abs_env/card.py). Edit those, not this file. -->",
        "# ABS: anti-lock braking (`abs_env/ABS-v1`, `abs_env/ABS-v0`)",
        *(docs[env_id][0] for env_id, _ in envs),
        header(envs),
    ]
    for title in SECTIONS:
        present = [(env_id, env) for env_id, env in envs if title in docs[env_id][1]]
        if not present:
            continue
        parts.append(f"## {title}")
        for env_id, env in present:
            body = _markdown(_section(title, docs[env_id][1][title], env_id, env))
            parts += [f"### `{env_id}`", body] if len(present) > 1 else [body]
    for _, env in envs:
        env.close()
    return "\n\n".join(parts) + "\n"


def main() -> None:
    sys.stdout.write(page())


if __name__ == "__main__":
    main()
