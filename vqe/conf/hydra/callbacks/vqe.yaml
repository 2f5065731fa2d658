# Range checks (vqe.validation.validate) before Hydra creates any folder or file.
validate:
  _target_: vqe.app.ValidateCallback
