"""Turning uniform numbers into samples: maps of the square to directions and points, each with its pdf as a
named twin (samplers.py: cosine hemisphere, disks, triangles, cones, discrete distributions; the spherical
rectangle in spherical_rectangle.py), the MIS weight that combines two strategies (mis.py), and the two sample
patterns that feed them, Owen-scrambled Sobol and independent random numbers (patterns.py, with sobol.py's
machinery), and images looked up as Cycles looks them up (image_lookup.py). Pure functions: nothing here knows
about scenes (but the numbers of scene.IMAGE_EXTENSION) or devices."""
