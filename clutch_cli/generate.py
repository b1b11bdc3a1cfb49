"""``clutch generate-measured OUT.csv [--effect NAME | --set PARAM=VALUE ...] [--seed N] ...``.

Writes a synthetic measured data set (:mod:`clutch_analysis.generator`) with a hidden
effect: ``--effect NAME`` draws a seeded realistic magnitude of a candidate effect
(names as in ``docs/diagnose.md``), ``--set`` gives exact values (repeatable), neither
means the nominal model (null case).  The effect is *not* written to the data file; with
``--truth FILE`` it is written to a separate JSON file.  Existing files are refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from clutch_core.config import ConfigError
from clutch_analysis.generator import EFFECTS, draw_effect, generate, load_generator_settings, parse_recipe
from clutch_analysis.measured import write_csv

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("generate-measured", help="synthetic measured data with a hidden effect",
                              description="Simulate manoeuvres with the project's models and a hidden "
                                          "effect, write them in the measured-data CSV schema with sensor noise.")
    p.add_argument("out", help="output .csv (must not exist)")
    p.add_argument("--effect", action="append", default=[], metavar="NAME",
                   help="hidden effect with a seeded magnitude (repeatable; see docs/diagnose.md)")
    p.add_argument("--set", action="append", default=[], metavar="PARAM=VALUE",
                   help="hidden effect with an exact value, e.g. fade_per_k=0.002 (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="random seed (magnitudes and noise)")
    p.add_argument("--recipe", default=None, help="manoeuvres, e.g. 'launch,heavy*4,hill_start' "
                                                  "(default: config/diagnose.yaml generator.default_recipe)")
    p.add_argument("--noise", type=float, default=1.0, help="sensor noise scale (1 = config values)")
    p.add_argument("--torque-sensor", action="store_true", help="also log a bench clutch-torque sensor")
    p.add_argument("--no-thermocouple", action="store_true", help="no pressure-plate thermocouple")
    p.add_argument("--no-vehicle-speed", action="store_true", help="no vehicle speed channel")
    p.add_argument("--truth", default=None, help="write the hidden effect to this JSON file (must not exist)")
    return p


def run(args) -> int:

    out = Path(args.out)
    if out.exists():
        raise ConfigError(f"{out}: already exists (refusing to overwrite)")
    truth_path = Path(args.truth) if args.truth else None
    if truth_path is not None and truth_path.exists():
        raise ConfigError(f"{truth_path}: already exists (refusing to overwrite)")
    if not args.noise >= 0.0:
        raise ConfigError(f"--noise: must be >= 0, got {args.noise}")
    st = load_generator_settings()
    rng = np.random.default_rng(args.seed)
    effects: dict[str, float] = {}
    for name in args.effect:
        effects.update(draw_effect(name, rng, st))
    known = {p for eff in EFFECTS.values() for p in eff}
    for item in args.set:
        k, sep, v = item.partition("=")
        if not sep or k not in known:
            raise ConfigError(f"--set {item!r}: expected PARAM=VALUE with PARAM one of {', '.join(sorted(known))}")
        try:
            effects[k] = float(v)
        except ValueError:
            raise ConfigError(f"--set {item!r}: value is not a number") from None
    recipe = parse_recipe(args.recipe) if args.recipe else None
    data, truth = generate(recipe, effects=effects, seed=args.seed + 1, noise_scale=args.noise,
                           thermocouple=not args.no_thermocouple, torque_sensor=args.torque_sensor,
                           vehicle_speed=not args.no_vehicle_speed, settings=st, source=str(out))
    write_csv(data, out, comment="synthetic measured data: clutch generate-measured (hidden effect not recorded)")
    if truth_path is not None:
        truth_path.write_text(json.dumps({"effects": truth["effects"], "recipe": truth["recipe"],
                                          "max_facing_temp_k": truth["max_facing_temp_k"], "seed": args.seed,
                                          "noise_scale": args.noise}, indent=2) + "\n")
    print(f"wrote {out}: {data.n} samples, {data.n_engagements} engagements, max facing temperature "
          f"{truth['max_facing_temp_k'] - 273.15:.0f} degC")
    return 0
