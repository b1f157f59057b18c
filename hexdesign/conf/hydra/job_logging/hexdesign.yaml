# Every app's Python logging (each app's defaults: override hydra/job_logging: hexdesign). The job log
# (<run dir>/<app>.log) holds every record with its time, logger and level: a study's story (each
# evaluation's start and result, resumes, retries, failures). The console shows hexdesign's own INFO
# records as plain lines and anything else with its logger and level (hexdesign.logs.ConsoleFormatter).
version: 1
formatters:
  detailed:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
  console:
    (): hexdesign.logs.ConsoleFormatter
handlers:
  console:
    class: logging.StreamHandler
    formatter: console
    stream: ext://sys.stdout
  file:
    class: logging.FileHandler
    formatter: detailed
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
root:
  level: INFO
  handlers: [console, file]
# Other libraries' INFO records that tell a user nothing, kept to WARNING and above (console and job log alike):
#  - torch: its import sets this itself, but a Ctrl-C during the import (an app imports torch only once its settings
#    are checked) leaves it unset, and torch's atexit records ("FakeTensor cache stats: ...") then reach the console
#  - mlflow.store.db.utils: "Creating initial MLflow database tables...", "Updating database tables" at a study's start
#    (mlflow sets its own top logger, "mlflow", when imported; its children keep what is set here)
loggers:
  torch:
    level: WARNING
  mlflow.store.db.utils:
    level: WARNING
disable_existing_loggers: false
