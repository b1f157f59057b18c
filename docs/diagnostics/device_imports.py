"""MLflow on the GPU machine, rehearsed here: the bundle of docs/device_mlflow.sh installed into a scratch folder
and every module that neither the GPU image (../shared/device/README.md lists it) nor the .device bundles provide
blocked at import, then a run logged to a local SQLite store. Compiled wheels of the bundle are cp312 (the GPU
image's Python): the same versions installed here stand in for them. Prints "mlflow ok" or the first module missing.

    python3 docs/diagnostics/device_imports.py          (after bash docs/device_mlflow.sh; run by it)
"""
import importlib.metadata as md
import importlib.util
import re
import subprocess
import sys
import tempfile

image = {"torch","numpy","scipy","pandas","matplotlib","pytest","onnx","onnxruntime","tqdm","filelock","jinja2","markupsafe","sympy","mpmath",
 "networkx","fsspec","typing_extensions","python-dateutil","pytz","tzdata","six","pillow","pyparsing","kiwisolver","cycler","fonttools",
 "contourpy","packaging","protobuf","coloredlogs","humanfriendly","flatbuffers","iniconfig","pluggy","pygments","nvidia","triton","setuptools","pip","pyyaml","requests","urllib3","idna","certifi","charset-normalizer"}
import glob
import os

missing = [n for n in ("google.protobuf", "mlflow", "torch") if importlib.util.find_spec(n.split(".")[0]) is None
           or (n == "google.protobuf" and importlib.util.find_spec(n) is None)]
if missing:  # the image's own packages stand in from this machine: without them the rehearsal proves nothing
    sys.exit(f"rehearsal not run: {', '.join(missing)} not installed here; `pip install -e \".[test]\"` first, then again")
scratch = tempfile.mkdtemp()
pure = [w for w in glob.glob(".device/mlflow/*.whl") if w.endswith("-none-any.whl")]
subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", f"{scratch}/site", *pure], check=True)
sys.path.insert(0, f"{scratch}/site")
sys.path.insert(1, os.getcwd())
bundle = set()
for w in glob.glob(".device/whl/*.whl") + glob.glob(".device/mlflow/*.whl"):
    bundle.add(re.sub(r"[-_.]+", "-", os.path.basename(w).split("-")[0]).lower())
allowed = {re.sub(r"[-_.]+", "-", n).lower() for n in image} | bundle | {"hexdesign", "warp-lang", "mlflow"}
deny = set()
for d in md.distributions():
    name = re.sub(r"[-_.]+", "-", d.metadata["Name"]).lower()
    if name in allowed: continue
    top = d.read_text("top_level.txt")
    tops = top.split() if top else [name.replace("-", "_")]
    deny.update(tops)
deny -= {"warp", "hexdesign", "tests", "hydra_plugins"}
class Block:
    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] in deny: raise ImportError(f"blocked (not on the GPU image): {fullname}")
sys.meta_path.insert(0, Block())
from hexdesign.optimize.objective import Outcome
from hexdesign.tracking.config import TrackingConfig
from hexdesign.tracking.mlflow_tracker import MlflowTracker

t = MlflowTracker(TrackingConfig(tracking_uri=f'sqlite:///{scratch}/mlflow.db', artifact_root=f'{scratch}/mlartifacts'))
print('mlflow ok, run', t.log_evaluation('device check', [0.5], Outcome(1.0)))
