"""policy/backends/vlm: transformers vision-language models (image-text-to-text), Qwen2-VL first."""
