#!/bin/sh
# The figures of docs/mapping_systems.md, by the documented command sequence.
# Run from the repository root with the venv's cardiac-unfold on PATH:  sh docs/scripts/mapping_systems.sh
set -eu
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
# 1) a synthetic CARTO 3 export (closed LA phantom, mapping-system faults, low-voltage patch, LAT, trace)
cardiac-unfold phantom carto_la_rough -o "$W/export"
# 2) import → 3) prepare + unfold (zero-click, standard layout) → 4) clinical voltage map
cardiac-unfold import-carto "$W/export" -o "$W/carto" --interpolate idw
cardiac-unfold la "$W/carto/1-LA.vtp" --layout standard -o "$W/la_unfold.vtp" --json "$W/la.json" \
    --color bipolar_mV --png docs/img/carto_la_bipolar.png
# 5) the catheter trace on the unfold, over the LAT map
cardiac-unfold catheter "$W/la_unfold.vtp" --positions "$W/carto/positions.csv" -o "$W/tips.csv" \
    --color lat_ms --png docs/img/carto_la_lat_catheter.png
# the real CARTO 3 export: its 1515 electrode/sensor positions on the unfold of its map 2-Map
E=../shared/data/openep_testingdata_carto/Carto/Export_Study-1-11_25_2021-15-01-32
if [ -d "$E" ]; then
    cardiac-unfold import-carto "$E" -o "$W/real"
    cardiac-unfold prepare "$W/real/2-Map.vtp" -o "$W/real_open.vtp" \
        --mv-plane 11.9,-3.6,16.1:-0.303,-0.953,0.003 --cut LSPV:42.1,91.7,15.8:0.303,0.953,-0.003
    cardiac-unfold la "$W/real_open.vtp" -o "$W/real_unfold.vtp" --boundary disc
    cardiac-unfold catheter "$W/real_unfold.vtp" --positions "$W/real/positions.csv" -o "$W/real_tips.csv" \
        --png docs/img/carto_real_traces.png --zoom-mm 6
fi
