#!/usr/bin/env bash
# Issue 19 item 4: MLflow's client for the GPU machine, whose image has none. Fills .device/mlflow
# (git-ignored) with the wheels that mlflow-skinny's SQLite tracking needs beyond the image and
# ../shared/device/prepare.sh's .device/whl (SQLAlchemy, alembic): about 20 MiB, carried in a call
# of its own after the three boot calls (call 1 has no room left):
#   run(carry=[".device/mlflow"], command=". /tmp/hexdesign-env.sh && bash docs/gpu_session.sh mlflow")
set -euo pipefail
root=$(git rev-parse --show-toplevel); cd "$root"
D=.device/mlflow; rm -rf $D; mkdir -p $D
PLAT="--only-binary=:all: --python-version 3.12 --implementation cp"
for p in manylinux_2_28_x86_64 manylinux_2_17_x86_64 manylinux2014_x86_64; do PLAT="$PLAT --platform $p"; done
python3 -m pip download -q --no-deps $PLAT -d $D \
  mlflow-skinny==3.18.0 mlflow-tracing==3.18.0 cachetools==7.3.6 gitpython==3.2.1 gitdb==4.0.12 smmap==5.0.3 \
  opentelemetry-api==1.46.1 opentelemetry-sdk==1.46.1 opentelemetry-proto==1.46.1 opentelemetry-semantic-conventions==0.67b1 \
  sqlparse==0.6.1 python-dotenv==1.2.2 databricks-sdk==0.176.0 google-auth==2.63.6 pyasn1==0.6.3 pyasn1-modules==0.4.2 \
  rsa==4.7.2 cloudpickle==3.1.3 \
  pydantic==2.13.4 pydantic-core==2.46.4 typing-inspection==0.4.2 annotated-types==0.7.0 fastapi==0.168.1 starlette==1.10.0 \
  annotated-doc==0.0.7 anyio==4.16.0 sniffio==1.3.1 python-multipart==0.0.34 lazy-importer==0.1.0 click==8.4.0 \
  cryptography==48.0.0 cffi==2.0.0 pycparser==3.0 ${EXTRA:-}
du -sh $D
# the bundle checked here, with every module the GPU image lacks blocked (docs/diagnostics/device_imports.py)
python3 docs/diagnostics/device_imports.py
