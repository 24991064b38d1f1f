"""Finding a figure and its joints in a picture."""
