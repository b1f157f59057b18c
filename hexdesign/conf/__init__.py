"""hexdesign's Hydra config tree, shipped inside the package so an installed wheel finds it.

Apps name it `pkg://hexdesign.conf` (Hydra's importlib-resources config source needs this file to count
the folder as a package); a user's own config directories join it through Hydra's search path
(`hydra.searchpath=[file:///my/confs]` or `--config-dir`)."""
