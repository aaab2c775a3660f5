from rx200_learn.gui.server import main

raise SystemExit(main())
