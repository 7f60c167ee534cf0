# A CPU-sized MCTS-EP run on WebShop's small set with SmolLM2-135M (issue #18's acceptance run):
#   mctsep run --config configs/webshop_cpu.yaml --out runs/webshop_cpu
# Stages: expert SFT on 200 train goals (the scripted shopper, docs/webshop.md),
# MCTS on 200 train goals, SFT on B (evaluated: the paper's "w/o DPO"), DPO on P (evaluated);
# then the base model; each evaluation on the first 200 test goals, one attempt each, as the paper
# (after IPR) does.
env:
  name: webshop
  max_steps: 15          # WebShop's own episode cap
policy:
  # Successive prompts extend each other, so a whole trajectory is one {"messages"} SFT row;
  # clicks are still chosen among the page's actions by prior.
  list_candidates: false
  # float32, not auto: a run that spans sessions meets machines with and without bf16 kernels,
  # and auto would evaluate some of its episodes in bfloat16 and others in float32
  dtype: float32
  text_proposals: 3      # search page: the instruction + the greedy query + 2 sampled ones
  max_new_tokens: 64     # a query that copies the instruction runs to ~50 tokens
search:
  simulations: 3         # the paper's budget
  max_depth: 10
  width: 3
  max_moves: 15
  prior_temperature: 10.0  # as configs/alfworld_cpu.yaml: SFT'd priors are too confident
  # clicks on an option already selected are kept out of the tree and its rollouts: the
  # uniform run (without it) had 22 of 68 B trajectories re-click an option, and its SFT on B
  # then did so in 81 of 200 evaluations (results/2026-12-20-webshop-uniform/)
  skip_idle: true
train:
  learning_rate: 4.0e-4
  dpo_learning_rate: 1.0e-4
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  grad_accum: 4
  reference: start
  precompute_reference: true
  max_length: 4096       # results pages are long: ten titles and prices per page
  adapter_dtype: float16 # adapters rounded when trained: the run's archive holds them exactly
  gradient_checkpointing: false
loop:
  iterations: 1
  expert_split: train
  expert_tasks: 200
  search_split: train
  # uniform, not the default stratified: training goals in the test split's proportions (81%
  # fashion, 90% ask for 2+ options). The first run drew stratified goals (20% per category)
  # and SFT on B learnt to buy before clicking every option (results/2026-12-19-webshop-cpu/)
  task_sample: uniform
  # 24 goals (the first start's) searched in 6 min (28 s a tree) but gave |B| = 9, |P| = 14: too
  # few rows to move an agent imitating 200 walkthroughs; 200 goals cost ~1.6 h
  search_tasks: 200
  eval_split: test
  eval_limit: 200
  eval_sample: first
  eval_sft_on_b: true
  eval_text_proposals: 1 # evaluation acts greedily: the greedy query (and the instruction)
  eval_without_b: true   # the paper's "w/o B": DPO on iteration 1's P from expert SFT
  # the base model loops search / back for all 15 steps (~1.6 min a goal, ~5 h for 200): its
  # row comes last, so that imitation against MCTS-EP is measured first in a multi-session run
  eval_base_last: true
  heldout_fraction: 0.34
parallel:
  workers: 2
