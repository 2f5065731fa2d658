# Range checks (vqe.config.validate) before Hydra creates any folder or file.
validate:
  _target_: vqe.app.ValidateCallback
