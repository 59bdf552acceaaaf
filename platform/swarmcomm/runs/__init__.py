"""Running experiments: training runs tracked in MLflow."""
