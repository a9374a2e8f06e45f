from graspaff.cli import main

main()
