#!/usr/bin/env bash
# dcg on a GPU, in one go (about 5 minutes on one GPU; every step has its own time limit, 8 minutes in all at most):
#   1. the CUDA tests: every device-taking path with device="cuda" (tests/test_devices.py and the grid's CUDA tests);
#   2. CrossGrid steps/s at 4,096, 16,384 and 65,536 envs on the GPU, and at 4,096 on one CPU thread beside it;
#   3. HER sampling (IndexSelectStorage + HindsightSampler + HindsightRelabel, 1M transitions) from a CUDA storage
#      and from a CPU one;
#   4. one short CrossGrid recipe run (recipes/her.py, her_grid.yaml, goals=targets, 10 cycles) with device=cuda
#      against the same run with device=cpu: wall time and the final coverages.
# The figures go to the file given as first argument (default benchmarks/gpu_check_results.txt), with the machine.
#
#   bash benchmarks/gpu_check.sh [RESULTS_FILE]
#
# Without CUDA it stops at once, saying so (exit code 3), and writes nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PY:-.venv/bin/python}"
OUT="${1:-benchmarks/gpu_check_results.txt}"

if ! "$PY" -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)'; then
    echo "gpu_check.sh: CUDA is not available here (torch.cuda.is_available() is False): nothing to check, nothing written" >&2
    exit 3
fi

RUNS="$(mktemp -d)"
trap 'rm -rf "$RUNS"' EXIT
{
    echo "# benchmarks/gpu_check.sh, $(date -u +%Y-%m-%dT%H:%M:%SZ), commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
    "$PY" -c 'import torch, platform, os; print(f"# {torch.cuda.get_device_name(0)}, CUDA {torch.version.cuda}, torch {torch.__version__}; {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}")'
} > "$OUT"

echo "== 1. CUDA tests" >&2
timeout 180 "$PY" -m pytest -q -x -p no:cacheprovider tests/test_devices.py tests/envs/test_grid.py \
    tests/recipes/test_config_checks.py -k cuda | tee "$RUNS/tests.log" >&2
echo "cuda tests: $(tail -n 1 "$RUNS/tests.log")" >> "$OUT"

echo "== 2, 3. grid steps/s and HER sampling, GPU then CPU" >&2
timeout 150 "$PY" benchmarks/device_throughput.py --device cuda --envs 4096,16384,65536 | grep '^figure' >> "$OUT"
timeout 90 "$PY" benchmarks/device_throughput.py --device cpu --envs 4096 --repeats 2 | grep '^figure' >> "$OUT"

echo "== 4. a short CrossGrid recipe run, device=cuda then device=cpu" >&2
for device in cuda cpu; do
    start=$(date +%s.%N)
    timeout 120 "$PY" recipes/her.py config=recipes/configs/her_grid.yaml goals=targets cycles=10 eval_every=5 \
        progress=false device="$device" out="$RUNS/$device" >&2
    end=$(date +%s.%N)
    "$PY" - "$RUNS/$device/metrics.csv" "$device" "$start" "$end" >> "$OUT" <<'EOF'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
last, device, wall = rows[-1], sys.argv[2], float(sys.argv[4]) - float(sys.argv[3])
print(
    f"figure {device} her.py her_grid goals=targets 10 cycles: {wall:.1f} s wall (process), loop {last['wall_s']} s; "
    f"env_steps {last['env_steps']}, coverage_space {float(last['coverage_space']):.2f}, "
    f"coverage_target {float(last['coverage_target']):.2f}"
)
EOF
done
echo "gpu_check.sh: figures written to $OUT" >&2
cat "$OUT"
