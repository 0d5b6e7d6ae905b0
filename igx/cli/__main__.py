from igx.cli import main

main()
