#!/usr/bin/env bash
# Make a Python environment from which QGIS's own Python imports pvrelief, and install the QGIS plugin
# that puts pvrelief's Processing provider in QGIS's Processing toolbox.
#
#   scripts/qgis-env.sh DIR [PVRELIEF]     PVRELIEF: a path or requirement (default: this checkout)
#
# QGIS runs plugins in the system's Python with the system's NumPy: the environment sees the system's
# packages (--system-site-packages, for QGIS's own modules), keeps that NumPy (QGIS's GDAL bindings are
# built against it) and gets pvrelief with the rest of its dependencies. The plugin (pvrelief_processing)
# goes into QGIS's profile: $QGIS_CUSTOM_CONFIG_PATH/profiles/default when that is set (QGIS's own
# variable), else ~/.local/share/QGIS/QGIS3/profiles/default; it is enabled there. Then start QGIS as usual
# (Processing > Toolbox > pvrelief), or run DIR/bin/qgis_process (QGIS's, with the environment's settings).
set -euo pipefail
if [ $# -lt 1 ]; then echo "usage: $0 DIR [PVRELIEF]" >&2; exit 2; fi
dir=$(mkdir -p "$1" && cd "$1" && pwd)
source=${2:-$(cd "$(dirname "$0")/.." && pwd)}
# Debian's qgis_process is a shell wrapper that passes QGIS_OPTS of /etc/default/qgis (--noversioncheck,
# which qgis_process refuses: "Command --noversioncheck not known!"); the program itself is qgis_process.bin.
real=$(command -v qgis_process.bin || command -v qgis_process || true)
[ -n "$real" ] || { echo "$0: qgis_process not found (install QGIS first: apt-get install qgis python3-qgis)" >&2
                    exit 2; }
# QGIS's Python: the system's (python3-qgis), which may not be the first python3 on PATH.
python=""
for candidate in ${QGIS_PYTHON:-} /usr/bin/python3 python3; do
    if "$candidate" -c "import qgis.core" >/dev/null 2>&1; then python=$candidate; break; fi
done
[ -n "$python" ] || { echo "$0: no Python imports qgis.core (install python3-qgis, or set QGIS_PYTHON to" \
                      "QGIS's Python)" >&2; exit 2; }
read -r python numpy_version < <("$python" -c "import sys, numpy; \
print('%s/bin/python%d.%d' % (sys.base_prefix, *sys.version_info[:2]), numpy.__version__)")
"$python" -m venv --system-site-packages "$dir"
pip="$dir/bin/python -m pip"
echo "numpy==$numpy_version" > "$dir/constraints.txt"
$pip install --quiet --upgrade --constraint "$dir/constraints.txt" "$source"
site=$("$dir/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
version=$("$dir/bin/python" -c "import pvrelief; print(pvrelief.__version__)" 2>/dev/null | tail -n 1)

# The plugin: a folder named unlike the pvrelief package (QGIS imports a plugin by its folder's name).
plugin="$dir/share/qgis-plugin/pvrelief_processing"
mkdir -p "$plugin"
cat > "$plugin/metadata.txt" <<INI
[general]
name=pvrelief
description=Surface relief analysis and illustrative shading of DEMs and LiDAR (Processing algorithms)
about=The pvrelief Processing provider: the relief picture (a shaded RGBA Cloud-Optimised GeoTIFF) and the
    relief products (float32 bands) of an elevation raster or a LAS/LAZ point cloud, as the pvrelief command
    writes them. Installed by pvrelief's scripts/qgis-env.sh, with the environment $dir.
version=$version
qgisMinimumVersion=3.22
author=pvrelief
hasProcessingProvider=yes
category=Analysis
INI
cat > "$plugin/__init__.py" <<PY
"""pvrelief's Processing provider for QGIS (written by pvrelief's scripts/qgis-env.sh)."""
import site
import sys

ENVIRONMENT = "$site"


def _use_environment():
    """Put the environment's packages (pvrelief and its dependencies) before the system's."""
    if ENVIRONMENT in sys.path:
        return
    before = list(sys.path)
    site.addsitedir(ENVIRONMENT)
    sys.path[:] = [p for p in sys.path if p not in before] + before


def classFactory(iface):
    _use_environment()
    from pvrelief.qgis_provider import classFactory as factory

    return factory(iface)
PY
# Launcher: QGIS's qgis_process, offscreen without a display (with the GRASS libraries, as Debian's wrapper).
# QGIS's Python finds its home through the first python3 on PATH: the environment's (another one, say an
# activated virtual environment's, would give it a foreign standard library and crash it).
grass=$(ls -d /usr/lib/grass*/lib 2>/dev/null | head -n 1 || true)
cat > "$dir/bin/qgis_process" <<SH
#!/bin/sh
# QGIS's qgis_process, without Debian's QGIS_OPTS (made by pvrelief's scripts/qgis-env.sh)
${grass:+export LD_LIBRARY_PATH="\${LD_LIBRARY_PATH:+\$LD_LIBRARY_PATH:}$grass"}
export PATH="$dir/bin:\$PATH"
if [ -z "\${DISPLAY:-}\${WAYLAND_DISPLAY:-}" ]; then export QT_QPA_PLATFORM="\${QT_QPA_PLATFORM:-offscreen}"; fi
exec "$real" "\$@"
SH
chmod +x "$dir/bin/qgis_process"
gui=$(command -v qgis || true)
if [ -n "$gui" ]; then
    cat > "$dir/bin/qgis" <<SH
#!/bin/sh
# QGIS (the GUI), from a shell whose python3 may be another one (made by pvrelief's scripts/qgis-env.sh)
export PATH="$dir/bin:\$PATH"
exec "$gui" "\$@"
SH
    chmod +x "$dir/bin/qgis"
fi

# Into QGIS's profile, enabled there.
root=${QGIS_CUSTOM_CONFIG_PATH:-${XDG_DATA_HOME:-$HOME/.local/share}/QGIS/QGIS3}
plugins="$root/profiles/default/python/plugins"
mkdir -p "$plugins"
rm -rf "$plugins/pvrelief_processing"
cp -r "$plugin" "$plugins/"
"$dir/bin/qgis_process" plugins enable pvrelief_processing >/dev/null 2>&1 || true
"$dir/bin/qgis_process" list 2>/dev/null | grep -q "pvrelief:render" || {
    echo "$0: the plugin is installed in $plugins but qgis_process does not list the pvrelief provider:" >&2
    "$dir/bin/qgis_process" list 2>&1 | tail -n 5 >&2; exit 1; }
echo "pvrelief for QGIS: the plugin pvrelief_processing in $plugins (enabled)"
echo "qgis_process: $dir/bin/qgis_process run pvrelief:render -- INPUT=dem.tif OUTPUT=dem-relief.tif"
