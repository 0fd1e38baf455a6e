from tests.tokenization.dataset_fixture import built, fresh_out  # noqa: F401  (pytest fixtures)
