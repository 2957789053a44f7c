from cartpush.cli import main

raise SystemExit(main())
