"""Posed meshes -> pixels with Mitsuba 3: camera, scene, renderer, passes."""
