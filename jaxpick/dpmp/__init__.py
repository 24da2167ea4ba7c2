"""jaxpick.dpmp: the deep ProMP from the eye-in-hand image (d-PMP), as in the source.

It sits above :mod:`jaxpick.pipeline` (it renders the simulated plants and observes them with
the pipeline's camera) and uses :mod:`jaxpick.promp` for the ProMP maths (the goal-conditioned
MLP :mod:`jaxpick.promp.deep`, the trajectory KL). Modules (see ``docs/promp.md``):

- :mod:`jaxpick.dpmp.image_dataset`: the data set of (image, target box, demonstration
  ProMP) per view, ``build_dataset`` / ``save_dataset`` / ``load_dataset``;
- :mod:`jaxpick.dpmp.image_model`: the CNN encoder and the weight-distribution head;
- :mod:`jaxpick.dpmp.image_train`: configs, KL training with Orbax checkpoints, prediction,
  patch embeddings;
- :mod:`jaxpick.dpmp.image_eval`: leave-one-cluster-out evaluation against the baselines.
"""
