"""Datasets in TRL formats, and SFT / DPO with TRL + PEFT LoRA."""
