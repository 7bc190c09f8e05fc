"""qtoolkit: model-based validation of nonlinear control for underactuated robots.

The first subject is "Quotient method for controlling the acrobot". The public entry points
are :class:`AcrobotParams` (parameters, SI units) and :class:`AcrobotModel` (the toolkit's
derived dynamics in the paper's coordinates), and the ``qtoolkit`` command line. The
subpackages are the stages of the pipeline, each importing only from the ones before it:
``core`` → ``paper`` → ``model`` → ``robots`` → ``method`` → ``lie`` → ``control`` → ``sim`` →
``checks`` → ``studies`` → ``report`` → ``cli``.
"""

from qtoolkit.core.params import AcrobotParams, LumpedConstants

__version__ = "0.1.0"

__all__ = ["AcrobotModel", "AcrobotParams", "LumpedConstants", "__version__"]


def __getattr__(name: str):
    # AcrobotModel compiles sympy expressions on first use; import it lazily so that
    # ``import qtoolkit`` (and ``qtoolkit --help``) stays fast.
    if name == "AcrobotModel":
        from qtoolkit.model.dynamics import AcrobotModel

        return AcrobotModel
    raise AttributeError(f"module 'qtoolkit' has no attribute {name!r}")
