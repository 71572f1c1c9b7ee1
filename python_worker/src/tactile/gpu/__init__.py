"""The GPU half on an offline node: the kit that carries the worker there (``kit``) and the bounded check that measures it (``check``)."""
