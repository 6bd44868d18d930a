"""``dessin optimize POSE -o OUT.json``: suggest a pose."""

from __future__ import annotations

import sys

from dessin import atomic
from dessin.arguments import METHOD_HELP, SEED_HELP, positive_int
from dessin.errors import UserError
from dessin.optimize.methods import CONTACT_MODELS, METHODS, PaperSettings, optimize
from dessin.optimize.objective import DEFAULT_OBJECTIVE, OBJECTIVES
from dessin.model.pose import hold_contacts, load_pose
from dessin.optimize.suggestion import headline


def register(sub) -> None:
    p = sub.add_parser("optimize", help="suggest a nearby pose that is easier to hold")
    p.add_argument("pose", metavar="POSE", help="a pose file, or a shipped scenario's name (see `dessin scenarios`)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.json", help="where to write the suggested pose")
    add_method_arguments(p)
    p.add_argument("--warm-start", metavar="POSE", help="start from this pose (e.g. the previous suggestion)")
    p.set_defaults(func=run)


def add_method_arguments(p) -> None:
    p.add_argument("--method", choices=METHODS, default="fast", help=METHOD_HELP)
    p.add_argument("--contact-model", choices=CONTACT_MODELS, default="friction", help="friction (default) or paper")
    p.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    p.add_argument("--maxiter", type=positive_int, default=None, help="paper method: iteration limit (default 50000)")
    p.add_argument("--objective", choices=OBJECTIVES, default=None,  # None: the default, as Options' (batch resume)
                   help=f"volume (the paper's T+D+Q, limbs kept out of the body) or paper (the paper's T+D+Q "
                        f"exactly, to reproduce it); default {DEFAULT_OBJECTIVE}")
    p.add_argument("--alternatives", type=positive_int, default=1, metavar="K",
                   help="K distinct valid suggestions, best first: OUT, then OUT-2.json ... OUT-K.json beside it "
                        "(fast method)")
    p.add_argument("--no-slide", action="store_true",
                   help='every contact body stays where it is (as "slide": false on each contact)')

def _suggest(args, pose, warm=None):
    settings = PaperSettings(maxiter=args.maxiter) if args.maxiter else None
    return optimize(
        pose, method=args.method, contact_model=args.contact_model, seed=args.seed,
        warm_start=warm, paper_settings=settings, objective=args.objective,
    )


def summary(name: str, report: dict) -> str:
    """One line: method, time, evaluations, torque reduction and objective, drift."""
    return (
        f"{name}: {report['method']}/{report['contact_model']} {report['seconds']:.2f} s, "
        f"{report['evaluations']} evaluations, {headline(report)}, "
        f"contact drift {1000 * report['contact_drift_m']:.1f} mm, target error {1000 * report['target_error_m']:.1f} mm"
    )


def run(args) -> int:
    atomic.check_writable(args.output)
    pose = load_pose(args.pose)
    if args.no_slide:
        hold_contacts(pose)
    if not pose.contacts:
        raise UserError(
            "field 'contacts': none, so nothing holds the body up; add one, "
            'e.g. {"body": "foot_l", "normal": [0, 0, 1]} for a foot on the floor',
            where=args.pose,
        )
    warm = load_pose(args.warm_start) if args.warm_start else None
    from dessin.optimize.feasibility import require_valid  # statics and the objective: not for --help

    if args.alternatives > 1:
        return _alternatives(args, pose)
    out = _suggest(args, pose, warm)
    require_valid(out.report, args.pose)
    _save(out, args.output)
    print(summary(args.pose, out.report), file=sys.stderr)
    return 0


def _save(out, path) -> None:
    try:
        out.save(path)
    except OSError as e:
        raise UserError(f"cannot write: {e.strerror or e}", where=str(path)) from None


def _alternatives(args, pose) -> int:
    from dessin.errors import NoValidSuggestion
    from dessin.optimize.alternatives import alternative_path, alternatives

    if args.method != "fast" or args.warm_start:
        raise UserError("--alternatives searches with the fast method from its own starts; "
                        "leave out --method paper and --warm-start", where=args.pose)
    found = alternatives(pose, args.alternatives, seed=args.seed, contact_model=args.contact_model,
                         objective=args.objective)
    if not found:
        raise NoValidSuggestion("no search found a valid pose near this one", where=args.pose)
    for rank, out in enumerate(found, 1):
        _save(out.pose, alternative_path(args.output, rank))
        print(summary(f"{args.pose} #{rank} (from {out.report['start']})", out.report), file=sys.stderr)
    if len(found) < args.alternatives:
        print(f"dessin: {len(found)} distinct valid suggestions of the {args.alternatives} asked for", file=sys.stderr)
    return 0
