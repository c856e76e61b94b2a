# The C extension is declared here because cffi's setuptools hook needs setup(); everything else
# is in pyproject.toml. The builder is python/mecanav/_build_native.py.
#
# Package data: the shipped scenarios and robots stay at the top of the checkout (scenarios/,
# robots/), where users and docs expect them. A wheel build copies them into the package as
# mecanav/data/scenarios and mecanav/data/robots, so an installed mecanav finds them without a
# checkout (python/mecanav/paths.py). An editable install reads the checkout's folders instead.
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SHIPPED = ("scenarios", "robots")


class build_py_with_data(build_py):
    """build_py that also copies ``scenarios/*.toml`` and ``robots/*.toml`` into the package."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # the package reads the checkout's folders (mecanav.paths)
        # build/py/lib persists between builds: a module deleted from python/mecanav must not
        # live on in the next wheel
        keep = {Path(p).resolve() for p in super().get_outputs(include_bytecode=0)}
        for stale in (Path(self.build_lib) / "mecanav").rglob("*.py"):
            if stale.resolve() not in keep:
                stale.unlink()
        # likewise a fresh copy of the data each build
        shutil.rmtree(Path(self.build_lib) / "mecanav" / "data", ignore_errors=True)
        for name in SHIPPED:
            dest = Path(self.build_lib) / "mecanav" / "data" / name
            self.mkpath(str(dest))
            for src in sorted((ROOT / name).glob("*.toml")):
                self.copy_file(str(src), str(dest / src.name))

    def get_outputs(self, include_bytecode=1):
        out = super().get_outputs(include_bytecode)
        if not getattr(self, "editable_mode", False):
            for name in SHIPPED:
                out += [str(Path(self.build_lib) / "mecanav" / "data" / name / p.name)
                        for p in sorted((ROOT / name).glob("*.toml"))]
        return out


# setuptools' own build tree goes under build/py, beside make's (build/host, build/firmware, ...).
setup(cffi_modules=["python/mecanav/_build_native.py:ffibuilder"], cmdclass={"build_py": build_py_with_data},
      options={"build": {"build_base": "build/py"}})
