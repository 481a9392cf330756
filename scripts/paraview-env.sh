#!/usr/bin/env bash
# Make a Python environment from which ParaView's own Python (pvpython and the GUI) imports pvrelief.
#
#   scripts/paraview-env.sh DIR [PVRELIEF]     PVRELIEF: a path or requirement (default: this checkout)
#
# ParaView brings its own VTK: the environment sees ParaView's Python packages (--system-site-packages),
# gets pvrelief without its pip VTK (--no-deps), and a PyVista that runs on ParaView's VTK. Then run
# DIR/bin/pvpython or DIR/bin/paraview: ParaView's own programs with the environment on their path.
set -euo pipefail
if [ $# -lt 1 ]; then echo "usage: $0 DIR [PVRELIEF]" >&2; exit 2; fi
dir=$(mkdir -p "$1" && cd "$1" && pwd)
source=${2:-$(cd "$(dirname "$0")/.." && pwd)}
command -v pvpython >/dev/null || { echo "$0: pvpython not found (install ParaView first)" >&2; exit 2; }
# ParaView's Python and NumPy: the environment must use the same ones (not the first python on PATH).
read -r python numpy_version < <(pvpython -c "import sys, numpy; \
print('%s/bin/python%d.%d' % (sys.base_prefix, *sys.version_info[:2]), numpy.__version__)" 2>/dev/null | tail -n 1)
"$python" -m venv --system-site-packages "$dir"
pip="$dir/bin/python -m pip"
$pip install --quiet --no-deps "$source"
# PyVista 0.45 and later import VTK modules that Debian's ParaView 5.11 does not build
# (vtkImagingMorphological); 0.48 and later want VTK >= 9.3.1. 0.43 and 0.44 run on its VTK 9.2.
$pip install --quiet --no-deps "pyvista>=0.43,<0.45"
# ParaView's matplotlib serves (a second one would break its mpl_toolkits).
$pip install --quiet "numpy==$numpy_version" scooby pooch typing-extensions "scipy>=1.10" "scikit-image>=0.22" \
    "pyopencl>=2023.1" "pocl-binary-distribution>=3.0" "tqdm>=4.60" "tifffile>=2023.1" "imagecodecs>=2023.1" \
    "lazy_loader>=0.3"
site=$("$dir/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
# ParaView links the system's OpenCL loader, which finds pyopencl's PoCL only by an absolute path.
mkdir -p "$dir/etc/OpenCL/vendors"
ls "$site"/pyopencl/.libs/libpocl-*.so > "$dir/etc/OpenCL/vendors/pvrelief-pocl.icd"
# and the system's (a distribution's PoCL builds kernels on CPUs the wheel's LLVM does not know: README)
for icd in /etc/OpenCL/vendors/*.icd; do [ -e "$icd" ] && cp "$icd" "$dir/etc/OpenCL/vendors/"; done
cat > "$site/sitecustomize.py" <<PY
"""Written by pvrelief's scripts/paraview-env.sh for ParaView's Python (pvpython, the GUI)."""
import inspect

# Debian's ParaView 5.11 loads Python plugins through a module that imports inspect.getargspec,
# which Python 3.11 removed: put it back (getfullargspec, whose .args ParaView reads).
if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec
PY
# Launchers: ParaView's programs with this environment on their path.
for program in pvpython paraview; do
    real=$(command -v $program || true)
    [ -n "$real" ] || continue
    cat > "$dir/bin/$program" <<SH
#!/bin/sh
# ParaView's $program with pvrelief (made by pvrelief's scripts/paraview-env.sh)
export PYTHONPATH="$site\${PYTHONPATH:+:\$PYTHONPATH}"
export OCL_ICD_VENDORS="\${OCL_ICD_VENDORS:-$dir/etc/OpenCL/vendors}"
exec "$real" "\$@"
SH
    chmod +x "$dir/bin/$program"
done
echo "pvrelief for ParaView: $dir/bin/pvpython, $dir/bin/paraview"
echo "plugin: $site/pvrelief/paraview_plugin.py"
