"""What the examples share: the broker's endpoints on the command line, and the repository's scenarios."""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # run from a checkout without `pip install ./python` too
SCENARIOS = os.path.join(HERE, "..", "..", "scenarios")


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--frontend", default="tcp://127.0.0.1:5555", help="the broker's frontend (commands)")
    p.add_argument("--backend", default="tcp://127.0.0.1:5556", help="the broker's backend (poses, states)")
    p.add_argument("--confirm-timeout", type=float, default=10.0, help="seconds each command may take to confirm")
    p.add_argument("--simulate", metavar="SCENARIO",
                   help="run in the lock-step simulator on this scenario file instead (jetswarm.simulate): the same "
                        "script, much faster than real time; --frontend/--backend are then unused")
    p.add_argument("--seed", type=int, default=1, help="with --simulate: the random seed")
    return p


def open_swarm(a):
    """The connect line: the live swarm at --frontend/--backend, or the lock-step simulator with --simulate."""
    import jetswarm

    if a.simulate:
        return jetswarm.simulate(a.simulate, seed=a.seed)
    return jetswarm.connect(a.frontend, a.backend)


def xy(text: str) -> tuple[float, float]:
    """'x,y' in metres."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not x,y") from None
    return x, y


def run(main) -> None:
    """Runs main(); a refused or unconfirmed command, or a wait that timed out, ends it with its message and
    exit code 1 (2 for a refused command: bad input), not a traceback."""
    import jetswarm

    name = os.path.basename(sys.argv[0])
    try:
        sys.exit(main())
    except jetswarm.Refused as e:
        print(f"{name}: refused: {e}", file=sys.stderr)
        sys.exit(2)
    except (jetswarm.NotConfirmed, jetswarm.WaitTimeout) as e:
        print(f"{name}: {e}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)
