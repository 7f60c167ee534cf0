#!/usr/bin/env bash
# Issue #17's GPU check, for a lent device machine (tool library `device`; one H100, 15 minutes
# of device time in all): search throughput and seconds per model call, with SmolLM2 and with a random
# model of Llama-3.1-8B's architecture. Run from the repository root with the venv active:
#   bash benchmarks/gpu_check.sh 2>&1 | tee "$OUT/gpu_check.log"
# Each step has its own time limit so one slow step cannot eat the machine's budget.
set -uo pipefail
nvidia-smi --query-gpu=name,memory.total --format=csv || true
python -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())"
timeout 150 python benchmarks/gpu_speed.py --arch smollm2 --tasks 4 --max-moves 50 || echo "gpu_speed smollm2: failed or timed out"
timeout 150 python benchmarks/gpu_speed.py --arch smollm2 --tasks 8 --max-moves 50 --batch 8 || echo "gpu_speed smollm2 lockstep: failed or timed out"
timeout 200 python benchmarks/gpu_speed.py --arch llama-8b --tasks 2 --max-moves 50 || echo "gpu_speed llama-8b: failed or timed out"
