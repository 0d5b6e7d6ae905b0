"""Writing the registry's runs out: tidy curves (CSV, Parquet), portable bundles (and importing
them), TensorBoard event files, MLflow runs. Reads through igx.runs; never imports torch, except
to place a bundle's checkpoints."""
