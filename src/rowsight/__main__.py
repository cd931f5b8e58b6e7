from rowsight.cli.main import main

main()
