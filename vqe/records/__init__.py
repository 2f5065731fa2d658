"""Run records: the Parquet schema and writer, snapshots, MLflow logging (driver only)."""
