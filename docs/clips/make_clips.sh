#!/usr/bin/env bash
# The clips of docs/render.md and the README, made by the commands they show. Run from the
# repository root: `bash docs/clips/make_clips.sh` (a few minutes; runs land in runs/clips/).
# The shield runs' summaries are copied next to the clips (the numbers quoted with them).
set -euo pipefail
RS=${RS:-rarl-safe}
RUNS=runs/clips
OUT=docs/clips
for scenario in highway-merge-v0 intersection-v0 roundabout-v0; do
    $RS shield --scenario "$scenario" --controller careless --steps 600 --seed 0 --no-shield \
        --record --out "$RUNS/$scenario"
    cp "$RUNS/$scenario/summary.json" "$OUT/$scenario.summary.json"
done
# the highway is 2 km long: follow the unshielded run's second at-fault vehicle
$RS render --force "$RUNS/highway-merge-v0/recording.npz" \
    --beside "$RUNS/highway-merge-v0/recording_unshielded.npz" \
    --follow hw_in.5 --from 25 --to 55 --out "$OUT/highway-merge-v0.gif"
$RS render --force "$RUNS/intersection-v0/recording.npz" \
    --beside "$RUNS/intersection-v0/recording_unshielded.npz" \
    --from 10 --to 40 --out "$OUT/intersection-v0.gif"
$RS render --force "$RUNS/roundabout-v0/recording.npz" \
    --beside "$RUNS/roundabout-v0/recording_unshielded.npz" \
    --to 30 --window 260 --out "$OUT/roundabout-v0.gif"
# real data: NGSIM US-101 in CommonRoad format (the shared data folder), 10 s in real time
$RS replay ../shared/data/commonroad-ngsim/USA_US101-4_1_T-1.xml --out "$RUNS/us101" --record
cp "$RUNS/us101/replay.json" "$OUT/us101.replay.json"
$RS render --force "$RUNS/us101/recording.npz" --speedup 1 --out "$OUT/us101.gif"
ls -l "$OUT"/*.gif
