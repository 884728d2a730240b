"""``rarl-safe shield``: drive a scenario's controlled vehicles with a controller, every
proposal passing through the risk posterior and the shield; report what happened
(docs/tutorial_shield.md)."""

from __future__ import annotations

import argparse
import contextlib
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import non_negative_int, positive_float, positive_int, share
from rarl_safe.commands._out import add_force_argument, prepare_out

DEFAULT_STEPS = 1200


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    from scenarios import DEMAND_LEVELS, list_scenarios

    p = subparsers.add_parser(
        "shield",
        help="shield an existing controller in a SUMO scenario and report collisions, "
             "throughput and interventions",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--scenario", required=True, choices=list_scenarios(),
                   help="scenario id ('rarl-safe scenarios' lists them)")
    p.add_argument("--demand", default="medium", choices=DEMAND_LEVELS,
                   help="demand level (vehicles per hour of each entry)")
    p.add_argument("--controller", required=True, metavar="NAME",
                   help="sumo (SUMO's Krauss + LC2013, aggressive), idm (IDM + MOBIL), random, "
                        "careless (mostly full throttle), policy:RUN_DIR (the policy of a "
                        "`rarl-safe train` run directory), or a Python callable "
                        "module:function with signature fn(scene, rng) -> accel | "
                        "(accel, lane_change) (docs/tutorial_shield.md)")
    p.add_argument("--steps", type=positive_int, default=DEFAULT_STEPS,
                   help="simulation steps of 0.1 s")
    p.add_argument("--seed", type=non_negative_int, default=0,
                   help="seed of the demand, SUMO, the controller and the risk filter")
    p.add_argument("--no-shield", action="store_true",
                   help="also run the same seed without the shield and report it under "
                        "'unshielded'")
    p.add_argument("--av-share", type=share, default=0.3,
                   help="share of the vehicles that the controller drives (0: the human-only "
                        "reference, no controlled vehicle)")
    sense = p.add_argument_group("sensing (docs/shield_delay.md): delayed, noisy readings")
    sense.add_argument("--sensing-delay-s", type=float, default=0.0,
                       help="true age of own speeds and controlled leaders' readings (V2V)")
    sense.add_argument("--sensing-human-delay-s", type=float, default=0.0,
                       help="true age of human leaders' and obstacles' readings (radar)")
    sense.add_argument("--sensing-gap-error-m", type=float, default=0.0,
                       help="largest error of a gap reading (uniform)")
    sense.add_argument("--sensing-speed-error-mps", type=float, default=0.0,
                       help="largest error of a speed reading (uniform)")
    sense.add_argument("--sensing-accel-error-mps2", type=float, default=0.0,
                       help="largest error of an acceleration the policy reads")
    sense.add_argument("--sensing-at-bounds", action="store_true",
                       help="set the four delays and errors above to the shield's default "
                            "sensing bounds (SensingBounds)")
    sense.add_argument("--ignore-sensing", action="store_true",
                       help="the shield takes the readings as exact and current "
                            "(SensingBounds.compensate=False; unsound, for comparison)")
    p.add_argument("--controller-timeout", type=positive_float, default=None, metavar="S",
                   help="stop the run with an error when one controller call (or its reset) "
                        "takes longer than S seconds (a stuck user controller)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default runs/shield/SCENARIO__DEMAND__CONTROLLER__sSEED)")
    p.add_argument("--record", action="store_true",
                   help="also write every step's vehicle states to DIR/recording.npz (and "
                        "recording_unshielded.npz) for 'rarl-safe render'")
    add_force_argument(p)
    p.set_defaults(handler=run)


def _sensing(args: argparse.Namespace) -> tuple[Any, Any]:
    """The run's SensingNoise and the shield's SensingBounds (None: the default) from the
    options."""
    from rarl_safe.shield.config import SensingBounds
    from rarl_safe.shielded_sumo.sensing import SensingNoise

    default = SensingBounds()
    if args.sensing_at_bounds:
        noise = SensingNoise(default.max_delay_s, default.human_max_delay_s, default.gap_error_m,
                             default.speed_error_mps, args.sensing_accel_error_mps2)
    else:
        noise = SensingNoise(args.sensing_delay_s, args.sensing_human_delay_s,
                             args.sensing_gap_error_m, args.sensing_speed_error_mps,
                             args.sensing_accel_error_mps2)
    bounds = SensingBounds(compensate=False) if args.ignore_sensing else None
    return noise, bounds


def _default_out(args: argparse.Namespace) -> Path:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", args.controller)
    return Path("runs") / "shield" / f"{args.scenario}__{args.demand}__{name}__s{args.seed}"


def run(args: argparse.Namespace) -> int:
    from rarl_safe._progress import StepProgress
    from rarl_safe.controllers import ControllerError, make_controller
    from rarl_safe.controllers.guarded import GuardedController
    from rarl_safe.shield import ShieldConfig
    from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield, table, write_outputs

    try:
        noise, bounds = _sensing(args)
        cfg = ShieldRunConfig(scenario=args.scenario, controller=args.controller,
                              demand=args.demand, steps=args.steps, seed=args.seed,
                              av_share=args.av_share, sensing=noise, shield_sensing=bounds)
        # resolve the controller before SUMO starts: a bad name fails at once
        GuardedController(make_controller(args.controller, ShieldConfig()),
                          args.controller_timeout)
    except (ControllerError, ValueError) as err:
        print(f"rarl-safe shield: error: {err}", file=sys.stderr)
        return 2
    out_dir = args.out if args.out is not None else _default_out(args)
    prepare_out(out_dir, "shield", force=args.force)
    variants = [True] + ([False] if args.no_shield else [])
    results: dict[bool, dict[str, Any]] = {}
    print(f"shield: {cfg.scenario}, demand {cfg.demand}, controller {cfg.controller}, "
          f"{cfg.steps} steps, seed {cfg.seed}")
    stop = StopRequest()
    with stop.installed():
        for shielded in variants:
            if stop.requested:
                break
            run_cfg = ShieldRunConfig(**{**cfg.__dict__, "shielded": shielded})
            label = "shielded" if shielded else "unshielded"
            ctrl = GuardedController(make_controller(args.controller, ShieldConfig()),
                                     args.controller_timeout)
            with StepProgress(cfg.steps, label, "step") as bar:
                try:
                    results[shielded] = run_shield(run_cfg, ctrl, progress=bar.update,
                                                   record=args.record,
                                                   should_stop=lambda: stop.requested)
                except ControllerError as err:
                    print(f"rarl-safe shield: error: {err}", file=sys.stderr)
                    return 2
    shielded_res, unshielded_res = results[True], results.get(False)
    paths = write_outputs(out_dir, shielded_res, unshielded_res)
    for shielded, res in results.items():
        if "recording" in res:
            name = "recording.npz" if shielded else "recording_unshielded.npz"
            paths.append(res["recording"].save(out_dir / name))
    print(table(shielded_res, unshielded_res))
    if stop.requested:
        print(f"rarl-safe shield: {stop.reason}: PARTIAL results of {shielded_res['steps']} of "
              f"{cfg.steps} steps written (summary.json has \"partial\": true)"
              + ("" if not args.no_shield or unshielded_res is not None
                 else "; the unshielded run was not started"), file=sys.stderr)
    for v in shielded_res["at_fault_events"][:10]:
        print(f"  at fault (shielded): t={v['time_s']:.1f} s {v['at_fault']} [{v['rule']}] "
              f"{v['collider']} -> {v['victim']} ({v['kind']})")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 130 if stop.requested else 0


class StopRequest:
    """Ctrl-C or SIGTERM during the run: the first one asks the runner to stop after the current
    step (what was run is written, marked partial); a second one interrupts at once."""

    def __init__(self) -> None:
        self.requested = False
        self.reason = ""

    def _handle(self, signum: int, _frame: Any) -> None:
        import signal

        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        self.reason = f"interrupted ({signal.Signals(signum).name})"
        print(f"\nrarl-safe shield: {self.reason}: stopping after this step and writing what "
              "was run (again to stop at once, writing nothing)", file=sys.stderr)

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        import signal

        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
