"""The writers behind :mod:`charanim.video`, one module per kind of output: the base every
writer shares (:mod:`~charanim.writers.base`), the temporaries beside the output
(:mod:`~charanim.writers.temp`), the video encoders (:mod:`~charanim.writers.encoders`) and
the outputs made of pictures (:mod:`~charanim.writers.pictures`). Use
:func:`charanim.video.open_writer` or :func:`charanim.video.write_video`, which pick one by
the output's suffix."""
