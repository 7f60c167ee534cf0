env:
  name: alfworld
  max_steps: 30
  data_path: null
  mode: null
policy:
  backend: hf
  model: null
  adapter: null
  device: auto
  dtype: float32
  history_window: null
  history_tokens: null
  list_candidates: false
  max_new_tokens: 32
  text_proposals: 3
  proposal_temperature: 1.0
  system_prompt: null
  action_score: sum
  state_representation: selective
  note_tokens: 64
  critic_model: null
  critic_question: 'Question: does the current state make progress toward the goal?
    Answer yes or no.'
  hf:
    cache_entries: 64
    cache_mb: 2048.0
    scoring: packed
    score_batch: 64
search:
  simulations: 3
  max_depth: 10
  width: 3
  expansion: top_k
  c_puct: 1.0
  prior_temperature: 10.0
  renormalise_prior: true
  puct_form: paper
  critic_threshold: 0.5
  use_critic: true
  gamma: 0.95
  pair_rule: paper
  pair_margin: 0.0
  pair_min_visits: 1
  max_moves: 15
  exclude_actions:
  - help
  skip_idle: false
  seed: 0
  memoise: true
train:
  lora_rank: 16
  adapter_dtype: float16
  lora_alpha: 32.0
  lora_dropout: 0.05
  learning_rate: 0.0004
  dpo_learning_rate: 0.0001
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  dpo_epochs: null
  max_steps: null
  batch_size: 1
  grad_accum: 4
  max_length: 2048
  long_rows: trim_history
  beta: 0.5
  loss_type: sigmoid
  rpo_alpha: 0.0
  reference: start
  precompute_reference: true
  dpo_shared_prompt: true
  gradient_checkpointing: false
  logging_steps: 1
  checkpoint_steps: 10
  seed: 0
  device: auto
  dtype: auto
  threads: null
  vision_sft: true
  vision_dpo: false
loop:
  iterations: 2
  expert_split: train
  expert_tasks: 1000
  search_split: train
  search_tasks: 150
  task_sample: stratified
  unseen_search_tasks: true
  search_unimitated_tasks: false
  eval_split: valid_seen
  eval_limit: null
  eval_sample: first
  eval_base: true
  eval_base_last: true
  eval_sft_on_b: true
  eval_without_b: true
  eval_text_proposals: null
  heldout_fraction: 0.2
  seed: 0
parallel:
  workers: 2
  ray_address: null
  task_timeout: null
  threads_per_worker: null
  gpus_per_worker: 0.0
  batch_tasks: 1
