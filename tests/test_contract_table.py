"""docs/faults.md's input-contract tables are the ones the code enforces: regenerated from
the nodes' contracts and parameter descriptors, they equal what the file holds."""
from cpg_bringup import contract_table


def test_the_contract_tables_in_docs_are_current():
    assert contract_table.main(['--check']) == 0, \
        'run python -m cpg_bringup.contract_table and commit docs/faults.md'
