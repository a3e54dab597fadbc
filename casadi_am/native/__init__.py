"""The generated C of the controller's steps: the symbolic steps (:mod:`.steps`), their C
folder (:mod:`.generate`, with DAQP's sources where asked, :mod:`.solver_source`), and
building and loading it (:mod:`.build`).

A floor above the allocation and the backends and below the controllers: the compiled loop,
the generated MPC controller and ``casadi-am codegen`` all use it, and it imports none of
them.
"""
