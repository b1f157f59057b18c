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
disable_existing_loggers: false
