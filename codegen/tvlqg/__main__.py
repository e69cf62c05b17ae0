from tvlqg.cli import main

raise SystemExit(main())
