"""MacroDiff+: physics-guided graph diffusion for macro placement.

Split like diffusers: ``model`` (dual-branch denoiser), ``scheduler`` (DDPM/DDIM), ``guidance``
(physics guidance on x0-hat), ``sampler`` (the pipeline); ``graph`` turns a flow ``Design`` into a
PyG ``HeteroData``; ``rewire``/``dataset``/``train`` build training data and a checkpoint.
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
