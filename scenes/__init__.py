"""Shipped data of sln-mitsuba: meshes, checkpoints, the default target, example graphs.

Installed as the package ``pipeline._scenes``; the code finds these files through
:func:`pipeline.resources.shipped`.
"""
