"""``learned-constraints train MODEL_KIND --data FILE --out MODEL``: fit a learned constraint.

The model kinds are a registry: ``MODEL_BUILDERS`` maps a name to a function that turns the
parsed :class:`TrainCommandOptions` into an unfitted estimator (anything with ``fit(X)``,
``save(path)``, ``codim`` and ``ambient_dim``). Adding a kind is one entry.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from learned_constraints.atomic_files import check_writable_destination
from learned_constraints.demonstration_files import read_demonstrations
from learned_constraints.ecomann.estimator import ECoMaNN
from learned_constraints.exceptions import InvalidOption, unknown_name_error
from learned_constraints.kinematic_features import KinematicFeatures
from learned_constraints.training import DEVICES
from learned_constraints.vae.estimator import VAE


@dataclass(frozen=True)
class TrainCommandOptions:
    """What the command line says about the model to train.

    Attributes:
        codim: ``--codim L`` or ``None``.
        latent_dim: ``--latent-dim M`` or ``None``.
        epochs: ``--epochs E`` or ``None`` (the estimator's default).
        mining_rounds: ``--mining-rounds R`` or ``None`` (ECoMaNN's default).
        refinement_iterations: ``--refinement-iterations N`` or ``None`` (ECoMaNN's default).
        hidden_sizes: ``--hidden W,W,...`` (hidden layer widths) or ``None`` (the estimator's default).
        beta: ``--beta B``, the VAE's KL weight, or ``None``.
        seed: ``--seed S``.
        progress: Show progress bars (off with ``--quiet``).
        robot: ``--robot MJCF`` or ``None``: the network sees poses of this robot's sites.
        joints: ``--joints A,B,...``: the robot's joints that the data's columns hold, in order.
        sites: ``--sites S,...``: the sites whose poses the network sees.
        keyframe: ``--keyframe K`` (name or index): where the joints not planned stand.
        device: ``--device``: where ECoMaNN's training runs (``cpu``, ``cuda`` or ``auto``).
    """

    codim: int | None = None
    latent_dim: int | None = None
    epochs: int | None = None
    mining_rounds: int | None = None
    refinement_iterations: int | None = None
    hidden_sizes: tuple[int, ...] | None = None
    beta: float | None = None
    seed: int = 0
    progress: bool = True
    robot: str | None = None
    joints: tuple[str, ...] | None = None
    sites: tuple[str, ...] | None = None
    keyframe: int | str | None = None
    device: str = "cpu"

    def __post_init__(self) -> None:
        robot_flags = {"--joints": self.joints, "--sites": self.sites, "--keyframe": self.keyframe}
        if self.robot is None:
            given = [flag for flag, value in robot_flags.items() if value is not None]
            if given:
                raise InvalidOption(f"{', '.join(given)} describe the robot of --robot MJCF; give --robot too.")
        elif self.joints is None or self.sites is None:
            raise InvalidOption("--robot needs --joints (the data's columns, in order) and --sites (what to watch).")
        for name in ("codim", "latent_dim", "epochs"):
            value = getattr(self, name)
            if value is not None and value < 1:
                flag = "--" + name.replace("_", "-")
                raise InvalidOption(f"{flag} must be >= 1, got {value}.")
        if self.mining_rounds is not None and self.mining_rounds < 0:
            raise InvalidOption(f"--mining-rounds must be >= 0, got {self.mining_rounds}.")
        if self.refinement_iterations is not None and self.refinement_iterations < 0:
            raise InvalidOption(f"--refinement-iterations must be >= 0, got {self.refinement_iterations}.")
        if self.beta is not None and not (self.beta >= 0 and self.beta != float("inf")):
            raise InvalidOption(f"--beta must be a finite number >= 0, got {self.beta}.")
        if self.seed < 0:
            raise InvalidOption(f"--seed must be a non-negative integer, got {self.seed}.")


def build_ecomann(options: TrainCommandOptions):
    """An unfitted :class:`~learned_constraints.ECoMaNN` for these options."""
    if options.latent_dim is not None:
        raise InvalidOption(
            "--latent-dim is a VAE option; ECoMaNN learns l constraints instead. Use --codim L "
            "(or leave it out to estimate l), or train a vae."
        )
    if options.beta is not None:
        raise InvalidOption("--beta is the VAE's KL weight; ECoMaNN has no such option.")
    kwargs = {"codim": options.codim, "seed": options.seed, "progress": options.progress, "device": options.device}
    if options.robot is not None:
        kwargs["features"] = KinematicFeatures.from_mjcf(
            options.robot, options.joints, options.sites, keyframe=options.keyframe
        )
    if options.epochs is not None:
        kwargs["epochs"] = options.epochs
    if options.mining_rounds is not None:
        kwargs["mining_rounds"] = options.mining_rounds
    if options.refinement_iterations is not None:
        kwargs["refinement_iterations"] = options.refinement_iterations
    if options.hidden_sizes is not None:
        kwargs["hidden_sizes"] = options.hidden_sizes
    return ECoMaNN(**kwargs)


def build_vae(options: TrainCommandOptions):
    """An unfitted :class:`~learned_constraints.VAE`; its fit rejects latent_dim >= d."""
    if options.codim is not None:
        raise InvalidOption("--codim is an ECoMaNN option; a VAE's co-dimension is d - latent_dim. Use --latent-dim M.")
    if options.robot is not None:
        raise InvalidOption("--robot (kinematic features) is an ECoMaNN option; train ecomann to use it.")
    if options.mining_rounds is not None:
        raise InvalidOption("--mining-rounds is an ECoMaNN option; a VAE does not mine spurious zeros.")
    if options.refinement_iterations is not None:
        raise InvalidOption("--refinement-iterations is an ECoMaNN option; a VAE has no zero set to refine.")
    if options.device != "cpu":
        raise InvalidOption("--device is an ECoMaNN option for now; the VAE trains on the CPU. Leave it out.")
    if options.latent_dim is None:
        raise InvalidOption("train vae needs --latent-dim M, the manifold's dimension (1 <= M <= d - 1).")
    kwargs = {"hidden_sizes": options.hidden_sizes}
    if options.beta is not None:
        kwargs["beta"] = options.beta
    return VAE(
        latent_dim=options.latent_dim, epochs=options.epochs, seed=options.seed, progress=options.progress, **kwargs
    )


MODEL_BUILDERS: dict[str, Callable[[TrainCommandOptions], object]] = {"ecomann": build_ecomann, "vae": build_vae}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``train`` sub-parser's description, arguments and ``run``."""
    parser.description = (
        "Fit a learned constraint to the points or recorded demonstrations in FILE and write the model to MODEL "
        "(atomically: a failed or interrupted run leaves an existing MODEL as it was)."
    )
    parser.add_argument("kind", help="model kind: " + ", ".join(sorted(MODEL_BUILDERS)))
    parser.add_argument(
        "--data",
        required=True,
        metavar="FILE",
        help="dataset .npz, (N, d) .npy or .csv, or demonstrations: an .npz of one (T_i, d) array each, a folder "
        "of .npy/.csv files (one each), or a .csv whose first column (headed 'demonstration') names them",
    )
    parser.add_argument("--out", required=True, metavar="MODEL", help="model file to write")
    parser.add_argument(
        "--codim", type=int, default=None, metavar="L", help="number of constraints l (default: estimated)"
    )
    parser.add_argument("--latent-dim", type=int, default=None, metavar="M", help="latent dimension m (VAE)")
    parser.add_argument("--epochs", type=int, default=None, metavar="E", help="maximum training epochs")
    parser.add_argument(
        "--mining-rounds",
        type=int,
        default=None,
        metavar="R",
        help="ECoMaNN: rounds of finding and training away spurious zeros after training (default 8; 0: none)",
    )
    parser.add_argument(
        "--refinement-iterations",
        type=int,
        default=None,
        metavar="N",
        help="ECoMaNN: float64 Gauss-Newton iterations that move the zero set onto the samples after training "
        "(default 50; 0: none)",
    )
    parser.add_argument(
        "--hidden", type=_widths, default=None, metavar="W,W,...", help="hidden layer widths, e.g. 64,64,64"
    )
    parser.add_argument(
        "--beta", type=float, default=None, metavar="B", help="KL weight of the VAE (default 0.1; the paper used 0.25)"
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    parser.add_argument(
        "--robot",
        metavar="MJCF",
        help="ECoMaNN: the robot's MuJoCo model (MJCF or URDF); the network then sees the poses of --sites, "
        "not the joint angles (the model stores the kinematics: the file is not needed to plan)",
    )
    parser.add_argument("--joints", type=_names, metavar="A,B,...", help="the joints of the data's columns, in order")
    parser.add_argument("--sites", type=_names, metavar="S,...", help="the sites whose poses the network sees")
    parser.add_argument("--keyframe", type=_keyframe, metavar="K", help="keyframe (name or index) of the other joints")
    parser.add_argument(
        "--device",
        choices=DEVICES,
        default="cpu",
        help="ECoMaNN: where training runs (default cpu; auto takes a GPU where torch sees one); "
        "the model file is the same kind either way",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=run)


def _widths(text: str) -> tuple[int, ...]:
    """``"64,64,32"`` -> ``(64, 64, 32)``."""
    try:
        widths = tuple(int(part) for part in text.split(","))
    except ValueError:
        widths = ()
    if not widths or min(widths) < 1:
        raise argparse.ArgumentTypeError(
            f"hidden layer widths must be integers >= 1 separated by commas, e.g. 64,64,32; got '{text}'"
        )
    return widths


def _names(text: str) -> tuple[str, ...]:
    """``"a,b"`` -> ``("a", "b")``."""
    names = tuple(part.strip() for part in text.split(","))
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected names separated by commas, e.g. shoulder,elbow; got '{text}'")
    return names


def _keyframe(text: str) -> int | str:
    """A keyframe index (digits) or name."""
    return int(text) if text.isdigit() else text


def _save_interrupted(model, out: Path) -> int:
    """Ctrl-C: keep the best model so far beside ``out`` (never over it) and say where it is."""
    kept = out.with_name(f"{out.stem}.interrupted{out.suffix or '.npz'}")
    model.save(kept)
    best = getattr(model, "best_epoch_", None)
    sys.stderr.write(
        f"learned-constraints train: interrupted; the best model so far (epoch {best}) is in {kept}; "
        f"{out} was left as it was.\n"
    )
    return 130


def run(args: argparse.Namespace) -> int:
    if args.kind not in MODEL_BUILDERS:
        raise unknown_name_error("model kind", args.kind, MODEL_BUILDERS)
    options = TrainCommandOptions(
        codim=args.codim,
        latent_dim=args.latent_dim,
        epochs=args.epochs,
        mining_rounds=args.mining_rounds,
        refinement_iterations=args.refinement_iterations,
        hidden_sizes=args.hidden,
        beta=args.beta,
        seed=args.seed,
        progress=not args.quiet,
        robot=args.robot,
        joints=args.joints,
        sites=args.sites,
        keyframe=args.keyframe,
        device=args.device,
    )
    model = MODEL_BUILDERS[args.kind](options)
    check_writable_destination(args.out)  # fail before training, not after it
    demonstrations = read_demonstrations(args.data)
    X = demonstrations.points
    # One demonstration (a dataset, an .npy, a plain .csv) is no grouping: the model is fitted as before.
    labels = demonstrations.labels if demonstrations.n_demonstrations > 1 else None
    model.fit(X, demonstrations=labels)
    if getattr(model, "interrupted_", False):
        return _save_interrupted(model, Path(args.out))
    model.save(args.out)
    seconds = getattr(model, "training_seconds_", float("nan"))
    sys.stdout.write(
        f"{args.kind}: learned l={model.codim} constraint(s) in d={model.ambient_dim} from {X.shape[0]} points "
        f"in {seconds:.1f} s; wrote {args.out}\n"
    )
    sys.stdout.write(_demonstrations_line(model, demonstrations.n_demonstrations, X.shape[0]) + "\n")
    return 0


def _demonstrations_line(model, n_demonstrations: int, n_points: int) -> str:
    """``Learned from N points of K demonstrations (set aside S points as off the constraint)``, and
    whether h is ECoMaNN's affine one.

    The counts are the model's (``n_demonstrations_``, ``set_aside_``: a bool mask, shape (N,)) where
    it records them; the set-aside part is left out for a model that sets nothing aside (the VAE).
    """
    if getattr(model, "n_demonstrations_", None) is not None:
        n_demonstrations = model.n_demonstrations_
    line = f"Learned from {n_points} points of {n_demonstrations} demonstration{'' if n_demonstrations == 1 else 's'}"
    set_aside = getattr(model, "set_aside_", None)
    if set_aside is not None:
        n_set_aside = int(set_aside.sum())
        line += f" (set aside {n_set_aside} point{'' if n_set_aside == 1 else 's'} as off the constraint)"
    if getattr(model, "hidden_sizes_", None) == ():
        line += "; h is affine in the network's inputs: held-out demonstrations keep it as well as the fitted ones"
    return line
